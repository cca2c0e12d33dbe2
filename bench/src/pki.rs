//! The secure transports a station reaches the gateway over, and the certificates (a CA,
//! the gateway's, a station's and a foreign one) and users the benches and tests issue for
//! them, as `launch/remote.toml`'s recipe does.

use std::path::{Path, PathBuf};

use rcgen::{BasicConstraints, CertificateParams, CertifiedIssuer, DnType, IsCa, KeyPair};
use serde::Serialize;

/// How a station reaches the gateway.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Scheme {
    /// Plain TCP, no authentication: the loopback default.
    Tcp,
    /// TLS over TCP with client certificates and user/password.
    Tls,
    /// QUIC (TLS 1.3 inside) with client certificates and user/password: `launch/remote.toml`.
    Quic,
}

impl Scheme {
    pub const SECURE: [Scheme; 2] = [Scheme::Quic, Scheme::Tls];

    pub fn name(self) -> &'static str {
        match self {
            Self::Tcp => "tcp",
            Self::Tls => "tls",
            Self::Quic => "quic",
        }
    }

    /// QUIC runs over UDP: its gateway's port must be free for UDP, not TCP.
    pub fn protocol(self) -> crate::net::Protocol {
        match self {
            Self::Tcp | Self::Tls => crate::net::Protocol::Tcp,
            Self::Quic => crate::net::Protocol::Udp,
        }
    }
}

/// Certificates made with rcgen: a CA; a server certificate for `localhost` and `127.0.0.1`
/// and a station certificate (`station`), both signed by it; a station certificate of another
/// CA (`foreign`); and a users file with a viewer and an operator.
pub struct Pki {
    pub dir: PathBuf,
}

impl Pki {
    pub fn new(dir: &Path) -> anyhow::Result<Self> {
        std::fs::create_dir_all(dir)?;
        let ca = |cn: &str| -> anyhow::Result<CertifiedIssuer<'static, KeyPair>> {
            let mut p = CertificateParams::new(Vec::new())?;
            p.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
            p.distinguished_name.push(DnType::CommonName, cn);
            Ok(CertifiedIssuer::self_signed(p, KeyPair::generate()?)?)
        };
        let (ours, theirs) = (ca("skyloop CA")?, ca("another CA")?);
        let issue = |file: &str, names: &[&str], by: &CertifiedIssuer<'_, KeyPair>| {
            let mut p =
                CertificateParams::new(names.iter().map(|n| n.to_string()).collect::<Vec<_>>())?;
            p.distinguished_name.push(DnType::CommonName, names[0]);
            let key = KeyPair::generate()?;
            let cert = p.signed_by(&key, by)?;
            std::fs::write(dir.join(format!("{file}.pem")), cert.pem())?;
            std::fs::write(dir.join(format!("{file}.key")), key.serialize_pem())?;
            anyhow::Ok(())
        };
        issue("server", &["localhost", "127.0.0.1"], &ours)?;
        issue("station", &["station"], &ours)?;
        issue("foreign", &["station"], &theirs)?;
        std::fs::write(dir.join("ca.pem"), ours.pem())?;
        std::fs::write(
            dir.join("users.txt"),
            "viewer:viewer-secret\noperator:operator-secret\n",
        )?;
        Ok(Self { dir: dir.into() })
    }

    pub fn path(&self, f: &str) -> String {
        self.dir.join(f).display().to_string()
    }

    /// The gateway's `[config.gateway.zenoh]` tables: its certificate, mTLS, the users file.
    pub fn gateway_toml(&self) -> String {
        format!(
            "[config.gateway.zenoh.transport.link.tls]\nlisten_certificate = {:?}\nlisten_private_key = {:?}\nroot_ca_certificate = {:?}\nenable_mtls = true\n[config.gateway.zenoh.transport.auth.usrpwd]\ndictionary_file = {:?}\n",
            self.path("server.pem"),
            self.path("server.key"),
            self.path("ca.pem"),
            self.path("users.txt"),
        )
    }

    /// A station's Zenoh settings: trust the CA, show the certificate `cert` (`station`,
    /// `foreign`, or `none` for no client certificate), log in as `user`.
    pub fn station(&self, cert: &str, user: &str, password: &str) -> toml::Table {
        let mtls = match cert {
            "none" => String::new(),
            c => format!(
                "enable_mtls = true\nconnect_certificate = {:?}\nconnect_private_key = {:?}\n",
                self.path(&format!("{c}.pem")),
                self.path(&format!("{c}.key"))
            ),
        };
        toml::from_str(&format!(
            "[transport.link.tls]\nroot_ca_certificate = {:?}\n{mtls}[transport.auth.usrpwd]\nuser = {user:?}\npassword = {password:?}\n",
            self.path("ca.pem")
        ))
        .expect("paths and names make valid TOML")
    }
}

impl Drop for Pki {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}
