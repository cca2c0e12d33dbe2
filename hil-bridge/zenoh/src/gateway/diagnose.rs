//! Why a station could not connect. Zenoh reports every failed session the same way ("Timeout!"),
//! whether nothing listens, the certificate is not trusted, it names another host, the gateway
//! refused the station's certificate, or the login was refused. So after a failure the station
//! retraces the way in with the same settings: the name, then for `tcp/` and `tls/` a TCP
//! connection and for `tls/` a TLS handshake of its own (rustls, as Zenoh's TLS link uses), for
//! `quic/` a QUIC handshake (quinn, as Zenoh's QUIC link uses), against the endpoint's host name
//! with the station's CA and client certificate. The first step that fails is the cause; if all
//! pass, what is left is the gateway's login or access policy.

use std::io::Read as _;
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::sync::Arc;
use std::time::Duration;

use rustls::pki_types::pem::PemObject;
use rustls::pki_types::{CertificateDer, PrivateKeyDer, ServerName};

/// How long each probe may take.
const PROBE: Duration = Duration::from_secs(2);

/// How long a probe listens after its handshake for the gateway's verdict on its certificate
/// (TLS 1.3 sends it after the client's handshake is done).
const VERDICT: Duration = Duration::from_millis(300);

/// The application protocols Zenoh's QUIC link offers (zenoh-link-commons, `quic::utils`).
const ZENOH_ALPN: [&[u8]; 5] = [b"zenoh-ms-mr", b"zenoh-ms", b"zenoh-mr", b"zenoh", b"hq-29"];

/// The likely cause of a failed connection to `endpoint` (a Zenoh endpoint such as
/// `quic/host:port`), with `extra` the station's Zenoh settings.
pub fn why_not(endpoint: &str, extra: &toml::Table) -> String {
    let (proto, address, host) = skyloop_types::endpoint_parts(endpoint);
    if !matches!(proto, "tcp" | "tls" | "quic") {
        return format!(
            "likely causes: the gateway is not running or listens elsewhere, or it refused this station's login ({proto}/ endpoints are not probed)"
        );
    }
    let addrs: Vec<SocketAddr> = match address.to_socket_addrs() {
        Ok(a) => a.collect(),
        Err(e) => return format!("unreachable: the address {address:?} does not resolve ({e})"),
    };
    let probe = if proto == "quic" {
        let Some(&addr) = addrs.first() else {
            return format!("unreachable: the address {address:?} does not resolve");
        };
        client_config(host, extra).and_then(|(c, _)| quic_handshake(c, addr, host, address))
    } else {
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
        client_config(host, extra).and_then(|(c, name)| tls_handshake(tcp, c, name, host))
    };
    match probe {
        Err(why) => why,
        Ok(()) if !mtls(extra) => {
            format!(
                "authentication refused: {proto} to the gateway verifies, so its login refused this station's user and password (or the gateway requires a client certificate: set enable_mtls, connect_certificate and connect_private_key), or its access policy"
            )
        }
        Ok(()) if usrpwd(extra) => format!(
            "authentication refused: {proto} to the gateway verifies and it took this station's certificate, so its login refused this station's user and password (or its access policy)"
        ),
        Ok(()) => format!(
            "authentication refused: {proto} to the gateway verifies, but no [transport.auth.usrpwd] user and password are set, which a remote gateway requires"
        ),
    }
}

fn tls_setting<'a>(extra: &'a toml::Table, key: &str) -> Option<&'a toml::Value> {
    extra.get("transport")?.get("link")?.get("tls")?.get(key)
}

/// Whether the station shows a client certificate (Zenoh's `enable_mtls`).
fn mtls(extra: &toml::Table) -> bool {
    tls_setting(extra, "enable_mtls").and_then(|v| v.as_bool()) == Some(true)
}

fn usrpwd(extra: &toml::Table) -> bool {
    extra
        .get("transport")
        .and_then(|t| t.get("auth"))
        .and_then(|a| a.get("usrpwd"))
        .is_some()
}

/// The station's TLS client: the roots of its `root_ca_certificate`, and its own certificate
/// when `enable_mtls` is set, for `host`.
fn client_config(
    host: &str,
    extra: &toml::Table,
) -> Result<(rustls::ClientConfig, ServerName<'static>), String> {
    let path = |key: &str| tls_setting(extra, key).and_then(|v| v.as_str());
    let Some(ca_path) = path("root_ca_certificate") else {
        return Err("untrusted certificate: no [transport.link.tls] root_ca_certificate is set, so the gateway's certificate cannot be verified (pass --zenoh with the vehicle's CA)".into());
    };
    let mut roots = rustls::RootCertStore::empty();
    for c in certificates(ca_path, "root_ca_certificate")? {
        roots
            .add(c)
            .map_err(|e| format!("root_ca_certificate {ca_path:?}: {e}"))?;
    }
    // ring: the provider Zenoh's TLS and QUIC links build. Deprecated for its lack of
    // post-quantum key exchange, which a probe that carries no data does not need.
    #[allow(deprecated)]
    let provider = Arc::new(rustls::crypto::ring::default_provider());
    let builder = rustls::ClientConfig::builder_with_provider(provider)
        .with_safe_default_protocol_versions()
        .map_err(|e| e.to_string())?
        .with_root_certificates(roots);
    let config = match (
        mtls(extra),
        path("connect_certificate"),
        path("connect_private_key"),
    ) {
        (false, ..) => builder.with_no_client_auth(),
        (true, Some(cert), Some(key)) => {
            let chain = certificates(cert, "connect_certificate")?;
            let key = PrivateKeyDer::from_pem_file(key)
                .map_err(|e| format!("connect_private_key {key:?} cannot be read ({e})"))?;
            builder
                .with_client_auth_cert(chain, key)
                .map_err(|e| format!("connect_certificate {cert:?}: {e}"))?
        }
        (true, ..) => {
            return Err("certificate refused: enable_mtls is set but connect_certificate or connect_private_key is not, so this station has no certificate to show".into());
        }
    };
    let name = ServerName::try_from(host.to_string())
        .map_err(|e| format!("name mismatch: {host:?} is not a host name ({e})"))?;
    Ok((config, name))
}

fn certificates(path: &str, field: &str) -> Result<Vec<CertificateDer<'static>>, String> {
    CertificateDer::pem_file_iter(path)
        .and_then(|certs| certs.collect())
        .map_err(|e| format!("untrusted certificate: {field} {path:?} cannot be read ({e})"))
}

/// A TLS handshake over `tcp`, then a short wait for the gateway's verdict on the client certificate.
fn tls_handshake(
    mut tcp: TcpStream,
    config: rustls::ClientConfig,
    name: ServerName<'static>,
    host: &str,
) -> Result<(), String> {
    let mut conn =
        rustls::ClientConnection::new(Arc::new(config), name).map_err(|e| e.to_string())?;
    let _ = tcp.set_read_timeout(Some(PROBE));
    let _ = tcp.set_write_timeout(Some(PROBE));
    let failed =
        |e: std::io::Error| match e.get_ref().and_then(|i| i.downcast_ref::<rustls::Error>()) {
            // rustls hands its own error inside the io::Error.
            Some(err) => explain(err, host),
            None => format!("the TLS handshake with the gateway failed: {e}"),
        };
    while conn.is_handshaking() {
        conn.complete_io(&mut tcp).map_err(failed)?;
    }
    // Zenoh speaks first from the station's side, so nothing but an alert can come back.
    let _ = tcp.set_read_timeout(Some(VERDICT));
    let mut stream = rustls::Stream::new(&mut conn, &mut tcp);
    match stream.read(&mut [0u8; 64]) {
        Err(e) if e.get_ref().is_some_and(|i| i.is::<rustls::Error>()) => Err(failed(e)),
        _ => Ok(()),
    }
}

/// A QUIC handshake with `addr`: TLS 1.3 inside, so the verdicts on both certificates come with it.
fn quic_handshake(
    mut config: rustls::ClientConfig,
    addr: SocketAddr,
    host: &str,
    address: &str,
) -> Result<(), String> {
    config.alpn_protocols = ZENOH_ALPN.iter().map(|p| p.to_vec()).collect();
    let crypto = quinn::crypto::rustls::QuicClientConfig::try_from(config)
        .map_err(|e| format!("the QUIC client cannot be set up: {e}"))?;
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| format!("the QUIC probe cannot start: {e}"))?;
    runtime.block_on(async {
        let local: SocketAddr = if addr.is_ipv4() {
            "0.0.0.0:0"
        } else {
            "[::]:0"
        }
        .parse()
        .expect("a socket address");
        let mut endpoint = quinn::Endpoint::client(local)
            .map_err(|e| format!("the QUIC probe cannot open a socket: {e}"))?;
        endpoint.set_default_client_config(quinn::ClientConfig::new(Arc::new(crypto)));
        let connecting = endpoint
            .connect(addr, host)
            .map_err(|e| format!("the QUIC probe cannot connect: {e}"))?;
        let outcome = match tokio::time::timeout(PROBE, connecting).await {
            Err(_) | Ok(Err(quinn::ConnectionError::TimedOut)) => Err(format!(
                "unreachable: nothing answers QUIC at {address} (the gateway is not running there, listens on another port or with TLS over TCP, or a firewall drops UDP)"
            )),
            Ok(Err(e)) => Err(explain_quic(&e, host)),
            // The gateway checks the station's certificate after this side's handshake is done.
            Ok(Ok(conn)) => match tokio::time::timeout(VERDICT, conn.closed()).await {
                Ok(e) => Err(explain_quic(&e, host)),
                Err(_) => {
                    conn.close(0u32.into(), b"probe");
                    Ok(())
                }
            },
        };
        endpoint.wait_idle().await;
        outcome
    })
}

/// quinn carries rustls's verdict as text: in a transport error when this side refused the
/// gateway's certificate, in the gateway's close when it refused this station's.
fn explain_quic(e: &quinn::ConnectionError, host: &str) -> String {
    use quinn::ConnectionError::{ConnectionClosed, TransportError};
    use rustls::CertificateError;
    match e {
        TransportError(t) => {
            let why = t.reason.as_str();
            let said = |names: &[&str]| names.iter().any(|n| why.contains(n));
            let verdict = if said(&["UnknownIssuer"]) {
                CertificateError::UnknownIssuer
            } else if said(&["NotValidForName", "not valid for name"]) {
                CertificateError::NotValidForName
            } else if said(&["Expired", "expired"]) {
                CertificateError::Expired
            } else {
                return format!("the QUIC handshake with the gateway failed: {t}");
            };
            explain(&rustls::Error::InvalidCertificate(verdict), host)
        }
        ConnectionClosed(close) => format!(
            "certificate refused: the gateway ended the QUIC handshake ({close}): it requires a client certificate signed by its CA"
        ),
        other => format!("the QUIC handshake with the gateway failed: {other}"),
    }
}

fn explain(e: &rustls::Error, host: &str) -> String {
    use rustls::{AlertDescription, CertificateError, Error};
    match e {
        Error::InvalidCertificate(CertificateError::UnknownIssuer) => {
            "untrusted certificate: the gateway's certificate is not signed by this station's root_ca_certificate".into()
        }
        Error::InvalidCertificate(
            CertificateError::NotValidForName | CertificateError::NotValidForNameContext { .. },
        ) => format!(
            "name mismatch: the gateway's certificate does not name {host:?}; connect by a name it holds, or remake it with {host} in its subjectAltName"
        ),
        Error::InvalidCertificate(
            CertificateError::Expired | CertificateError::ExpiredContext { .. },
        ) => "untrusted certificate: the gateway's certificate has expired".into(),
        Error::AlertReceived(
            alert @ (AlertDescription::CertificateRequired
            | AlertDescription::UnknownCA
            | AlertDescription::BadCertificate
            | AlertDescription::CertificateUnknown
            | AlertDescription::HandshakeFailure),
        ) => format!(
            "certificate refused: the gateway ended the TLS handshake ({alert:?}): it requires a client certificate signed by its CA"
        ),
        other => format!("the TLS handshake with the gateway failed: {other}"),
    }
}
