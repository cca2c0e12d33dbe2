//! Why a station could not connect. Zenoh reports every failed session the same way ("Timeout!"),
//! whether nothing listens, the certificate is not trusted, it names another host, or the login
//! was refused. So after a failure the station retraces the way in: the name, a TCP connection,
//! and for `tls/` a TLS handshake of its own with the station's CA (rustls, as Zenoh's TLS link
//! uses) against the endpoint's host name. The first step that fails is the cause; if all pass,
//! what is left is the gateway's login or access policy.

use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::sync::Arc;
use std::time::Duration;

use rustls::pki_types::pem::PemObject;
use rustls::pki_types::{CertificateDer, ServerName};

/// How long each probe may take.
const PROBE: Duration = Duration::from_secs(2);

/// The likely cause of a failed connection to `endpoint` (a Zenoh endpoint, `tls/host:port`),
/// with `extra` the station's Zenoh settings.
pub fn why_not(endpoint: &str, extra: &toml::Table) -> String {
    let (proto, rest) = endpoint.split_once('/').unwrap_or(("", endpoint));
    let address = rest.split('#').next().unwrap_or(rest);
    let host = address
        .rsplit_once(':')
        .map_or(address, |(h, _)| h)
        .trim_matches(['[', ']']);
    if !matches!(proto, "tcp" | "tls") {
        return format!(
            "likely causes: the gateway is not running or listens elsewhere, or it refused this station's login ({proto}/ endpoints are not probed)"
        );
    }
    let addrs: Vec<SocketAddr> = match address.to_socket_addrs() {
        Ok(a) => a.collect(),
        Err(e) => return format!("unreachable: the address {address:?} does not resolve ({e})"),
    };
    let Some(tcp) = addrs
        .iter()
        .find_map(|a| TcpStream::connect_timeout(a, PROBE).ok())
    else {
        return format!(
            "unreachable: nothing accepts TCP at {address} (the gateway is not running there, listens on another port, or a firewall is in the way)"
        );
    };
    if proto == "tcp" {
        return format!(
            "{address} accepts TCP, so the gateway there refused the session: it may listen with TLS (connect with tls/{address} and a root_ca_certificate), or refused this station's user and password"
        );
    }
    let ca = extra
        .get("transport")
        .and_then(|t| t.get("link"))
        .and_then(|l| l.get("tls"))
        .and_then(|t| t.get("root_ca_certificate"))
        .and_then(|c| c.as_str());
    let Some(ca) = ca else {
        return "untrusted certificate: no [transport.link.tls] root_ca_certificate is set, so the gateway's certificate cannot be verified (pass --zenoh with the vehicle's CA)".into();
    };
    match handshake(tcp, host, ca) {
        Err(why) => why,
        Ok(()) => {
            let login = extra
                .get("transport")
                .and_then(|t| t.get("auth"))
                .and_then(|a| a.get("usrpwd"))
                .is_some();
            if login {
                "authentication refused: TLS to the gateway verifies, so its login refused this station's user and password (or its access policy)".into()
            } else {
                "authentication refused: TLS to the gateway verifies, but no [transport.auth.usrpwd] user and password are set, which a remote gateway requires".into()
            }
        }
    }
}

/// A TLS handshake over `tcp` with the certificates of `ca_path` as roots, for `host`.
fn handshake(mut tcp: TcpStream, host: &str, ca_path: &str) -> Result<(), String> {
    let mut roots = rustls::RootCertStore::empty();
    let certs = CertificateDer::pem_file_iter(ca_path).map_err(|e| {
        format!("untrusted certificate: root_ca_certificate {ca_path:?} cannot be read ({e})")
    })?;
    for c in certs {
        let c = c.map_err(|e| format!("root_ca_certificate {ca_path:?}: {e}"))?;
        roots
            .add(c)
            .map_err(|e| format!("root_ca_certificate {ca_path:?}: {e}"))?;
    }
    // ring: the provider Zenoh's TLS link builds. Deprecated for its lack of post-quantum key
    // exchange, which a probe that carries no data does not need.
    #[allow(deprecated)]
    let provider = Arc::new(rustls::crypto::ring::default_provider());
    let config = rustls::ClientConfig::builder_with_provider(provider)
        .with_safe_default_protocol_versions()
        .map_err(|e| e.to_string())?
        .with_root_certificates(roots)
        .with_no_client_auth();
    let name = ServerName::try_from(host.to_string())
        .map_err(|e| format!("name mismatch: {host:?} is not a host name ({e})"))?;
    let mut conn =
        rustls::ClientConnection::new(Arc::new(config), name).map_err(|e| e.to_string())?;
    let _ = tcp.set_read_timeout(Some(PROBE));
    let _ = tcp.set_write_timeout(Some(PROBE));
    while conn.is_handshaking() {
        if let Err(e) = conn.complete_io(&mut tcp) {
            // rustls hands its own error inside the io::Error.
            return Err(
                match e.get_ref().and_then(|i| i.downcast_ref::<rustls::Error>()) {
                    Some(err) => explain(err, host, ca_path),
                    None => format!("the TLS handshake with the gateway failed: {e}"),
                },
            );
        }
    }
    Ok(())
}

fn explain(e: &rustls::Error, host: &str, ca_path: &str) -> String {
    use rustls::{CertificateError, Error};
    match e {
        Error::InvalidCertificate(CertificateError::UnknownIssuer) => format!(
            "untrusted certificate: the gateway's certificate is not signed by the CA in {ca_path}"
        ),
        Error::InvalidCertificate(
            CertificateError::NotValidForName | CertificateError::NotValidForNameContext { .. },
        ) => format!(
            "name mismatch: the gateway's certificate does not name {host:?}; connect by a name it holds, or remake it with {host} in its subjectAltName"
        ),
        Error::InvalidCertificate(
            CertificateError::Expired | CertificateError::ExpiredContext { .. },
        ) => "untrusted certificate: the gateway's certificate has expired".into(),
        Error::AlertReceived(alert) => format!(
            "the gateway ended the TLS handshake ({alert:?}): it may require a client certificate"
        ),
        other => format!("the TLS handshake with the gateway failed: {other}"),
    }
}
