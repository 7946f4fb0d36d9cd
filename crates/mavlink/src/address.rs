//! The link URLs MAVLink tools write, and the connections they open.

use mavlink::dialects::common::MavMessage;
use mavlink::{Connectable, ConnectionAddress};
use std::fmt;
use std::net::ToSocketAddrs;
use std::str::FromStr;
use std::time::{Duration, Instant};

/// How long a receive waits before the loops here get to send, check a deadline or stop.
pub const READ_TIMEOUT: Duration = Duration::from_millis(50);

#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error(
        "{0:?} is not a MAVLink link: expected udpout:HOST:PORT (send to a ground station \
         listening there, as QGroundControl does on 14550), udpin:HOST:PORT (listen there), \
         tcpout:HOST:PORT or tcpin:HOST:PORT"
    )]
    Url(String),
    #[error("{url}: {host_port} is no address here: {reason}")]
    Host {
        url: String,
        host_port: String,
        reason: String,
    },
    #[error(
        "{uavs} UAVs from system id {base} need ids up to {last}: MAVLink's are 1-255 (a lower \
         --mavlink-sysid-base, or fewer UAVs)"
    )]
    SystemIds { base: u8, uavs: usize, last: usize },
    #[error("cannot open the MAVLink link {url}: {source}")]
    Open {
        url: String,
        #[source]
        source: std::io::Error,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    UdpOut,
    UdpIn,
    TcpOut,
    TcpIn,
}

/// A validated link URL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LinkAddress {
    pub transport: Transport,
    /// `HOST:PORT`.
    pub host_port: String,
}

impl FromStr for LinkAddress {
    type Err = LinkError;

    fn from_str(url: &str) -> Result<Self, Self::Err> {
        let bad = || LinkError::Url(url.to_string());
        let (scheme, host_port) = url.trim().split_once(':').ok_or_else(bad)?;
        let transport = match scheme {
            "udpout" | "udp" => Transport::UdpOut,
            "udpin" => Transport::UdpIn,
            "tcpout" | "tcp" => Transport::TcpOut,
            "tcpin" => Transport::TcpIn,
            _ => return Err(bad()),
        };
        let (host, port) = host_port.rsplit_once(':').ok_or_else(bad)?;
        if host.is_empty() || port.parse::<u16>().map_or(true, |p| p == 0) {
            return Err(bad());
        }
        let resolved = host_port.to_socket_addrs().map_err(|e| LinkError::Host {
            url: url.to_string(),
            host_port: host_port.to_string(),
            reason: e.to_string(),
        })?;
        if resolved.count() == 0 {
            return Err(LinkError::Host {
                url: url.to_string(),
                host_port: host_port.to_string(),
                reason: "it resolves to nothing".into(),
            });
        }
        Ok(LinkAddress {
            transport,
            host_port: host_port.to_string(),
        })
    }
}

impl fmt::Display for LinkAddress {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let scheme = match self.transport {
            Transport::UdpOut => "udpout",
            Transport::UdpIn => "udpin",
            Transport::TcpOut => "tcpout",
            Transport::TcpIn => "tcpin",
        };
        write!(f, "{scheme}:{}", self.host_port)
    }
}

/// An open link: MAVLink 2 out, either version in.
pub type Link = mavlink::Connection<MavMessage>;

impl LinkAddress {
    /// Opens the link; a receive on it returns within [`READ_TIMEOUT`] (UDP) or 100 ms (TCP,
    /// the `mavlink` crate's own). `tcpin` waits here for its one client.
    pub fn open(&self) -> Result<Link, LinkError> {
        let url = self.to_string();
        let open_error = |source| LinkError::Open {
            url: url.clone(),
            source,
        };
        let mut link = match ConnectionAddress::parse_address(&url).map_err(open_error)? {
            ConnectionAddress::Udp(c) => c.read_timeout(READ_TIMEOUT).connect::<MavMessage>(),
            other => other.connect::<MavMessage>(),
        }
        .map_err(open_error)?;
        mavlink::MavConnection::set_protocol_version(&mut link, mavlink::MavlinkVersion::V2);
        mavlink::MavConnection::set_allow_recv_any_version(&mut link, true);
        Ok(link)
    }
}

/// How often a link that went away is opened again.
pub const REOPEN_PERIOD: Duration = Duration::from_secs(1);

/// A link that stays up for a thread that serves it (the fleet's, the watch's): a TCP peer
/// that went away is opened again every [`REOPEN_PERIOD`]; UDP never goes away (a peer that is
/// not there yet costs nothing).
pub struct LiveLink {
    address: LinkAddress,
    link: Option<Link>,
    next_open: Instant,
}

impl LiveLink {
    pub fn new(address: &LinkAddress, link: Link) -> LiveLink {
        LiveLink {
            address: address.clone(),
            link: Some(link),
            next_open: Instant::now(),
        }
    }

    /// The next message, if one came within the read timeout. While the link is down this
    /// tries to open it again when due, and waits a read timeout.
    pub fn recv(&mut self) -> Option<(mavlink::MavHeader, MavMessage)> {
        let Some(link) = self.link.as_ref() else {
            if Instant::now() >= self.next_open {
                self.next_open = Instant::now() + REOPEN_PERIOD;
                self.link = self.address.open().ok();
            }
            std::thread::sleep(READ_TIMEOUT);
            return None;
        };
        match mavlink::MavConnection::recv(link) {
            Ok(heard) => Some(heard),
            Err(e) if is_timeout(&e) || is_bad_frame(&e) => None,
            Err(_) => {
                self.drop_if_gone();
                None
            }
        }
    }

    /// Sends `message`; whether it went.
    pub fn send(&mut self, header: &mavlink::MavHeader, message: &MavMessage) -> bool {
        let Some(link) = self.link.as_ref() else {
            return false;
        };
        let sent = mavlink::MavConnection::send(link, header, message).is_ok();
        if !sent {
            self.drop_if_gone();
        }
        sent
    }

    fn drop_if_gone(&mut self) {
        if matches!(self.address.transport, Transport::TcpOut | Transport::TcpIn) {
            self.link = None;
        }
    }
}

/// Whether a receive error is only the read timeout.
pub fn is_timeout(e: &mavlink::error::MessageReadError) -> bool {
    match e {
        mavlink::error::MessageReadError::Io(io) => matches!(
            io.kind(),
            std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
        ),
        _ => false,
    }
}

/// Whether a receive error is a frame that did not parse (a message of another dialect, a bad
/// checksum): skipped, the link goes on.
pub fn is_bad_frame(e: &mavlink::error::MessageReadError) -> bool {
    matches!(e, mavlink::error::MessageReadError::Parse(_))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn link_urls_parse_as_mavlink_tools_write_them() {
        let a: LinkAddress = "udpout:127.0.0.1:14550".parse().unwrap();
        assert_eq!(a.transport, Transport::UdpOut);
        assert_eq!(a.to_string(), "udpout:127.0.0.1:14550");
        assert_eq!(
            "tcpout:localhost:5760"
                .parse::<LinkAddress>()
                .unwrap()
                .transport,
            Transport::TcpOut
        );
        for bad in [
            "",
            "udpout",
            "udp-out:1.2.3.4:5",
            "udpin:127.0.0.1",
            "udpin::80",
            "tcpout:h:0",
            "serial:/dev/ttyS0:57600",
        ] {
            let e = bad.parse::<LinkAddress>().unwrap_err().to_string();
            assert!(e.contains("not a MAVLink link"), "{bad}: {e}");
        }
        let e = "udpout:no.such.host.invalid:14550"
            .parse::<LinkAddress>()
            .unwrap_err();
        assert!(matches!(e, LinkError::Host { .. }), "{e}");
    }
}
