//! Where the live view listens: loopback unless allowed otherwise.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};

use crate::LiveError;

/// The default address (Foxglove's default WebSocket port on loopback).
pub const DEFAULT_ADDRESS: &str = "127.0.0.1:8765";

/// The address `text` names (`IP:PORT`, `[IPv6]:PORT`, `localhost:PORT`
/// or a port alone, on 127.0.0.1), refused when it is not a loopback
/// address unless `allow_remote`.
pub fn live_address(text: &str, allow_remote: bool) -> Result<SocketAddr, LiveError> {
    let bad = |reason: &str| LiveError::Address { text: text.into(), reason: reason.into() };
    let trimmed = text.trim();
    let address = if let Ok(port) = trimmed.parse::<u16>() {
        SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), port)
    } else if let Some(port) = trimmed.strip_prefix("localhost:") {
        let port = port.parse::<u16>().map_err(|_| bad("expected a port number after 'localhost:'"))?;
        SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), port)
    } else {
        trimmed.parse::<SocketAddr>().map_err(|_| bad("expected IP:PORT (127.0.0.1:8765), [::1]:PORT or a port"))?
    };
    if !address.ip().is_loopback() && !allow_remote {
        return Err(LiveError::NotLoopback { address });
    }
    Ok(address)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loopback_forms_are_accepted() {
        assert_eq!(live_address(DEFAULT_ADDRESS, false).unwrap(), "127.0.0.1:8765".parse().unwrap());
        assert_eq!(live_address("9001", false).unwrap(), "127.0.0.1:9001".parse().unwrap());
        assert_eq!(live_address("localhost:9002", false).unwrap(), "127.0.0.1:9002".parse().unwrap());
        assert_eq!(live_address("[::1]:9003", false).unwrap(), "[::1]:9003".parse().unwrap());
        assert_eq!(live_address("127.3.4.5:9004", false).unwrap(), "127.3.4.5:9004".parse().unwrap());
    }

    #[test]
    fn other_addresses_need_the_permission() {
        for text in ["0.0.0.0:8765", "192.168.10.5:8765", "[::]:8765"] {
            let e = live_address(text, false).unwrap_err();
            assert!(matches!(e, LiveError::NotLoopback { .. }), "{text}: {e}");
            assert!(e.to_string().contains("--live-allow-remote"), "{e}");
            assert_eq!(live_address(text, true).unwrap(), text.parse().unwrap());
        }
    }

    #[test]
    fn malformed_addresses_say_what_is_expected() {
        for text in ["", "host:1", "127.0.0.1", "127.0.0.1:99999", "localhost:x", "::1:80"] {
            let e = live_address(text, true).unwrap_err();
            assert!(matches!(e, LiveError::Address { .. }), "{text}: {e}");
            assert!(e.to_string().starts_with(&format!("--live {text}: expected")), "{e}");
        }
    }
}
