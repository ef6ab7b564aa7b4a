//! UDP links in rust-mavlink's connection-string form.
//!
//! - `udpout:HOST:PORT`: send to HOST:PORT from an ephemeral port (what PX4 SITL does towards
//!   QGroundControl on 14550 and the offboard API on 14540); replies from anyone are accepted and
//!   answered too.
//! - `udpin:HOST:PORT`: bind HOST:PORT and send to whoever has spoken (nothing is sent until a
//!   peer has spoken; this is rust-mavlink's `udpin` behaviour too).
//!
//! Sockets are non-blocking; the run loop polls them. We use std sockets and the `mavlink`
//! crate's framing ([`crate::codec`]) rather than its `MavConnection`, so each datagram is
//! parsed alone and every dropped frame can be counted.

use std::io::ErrorKind;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::time::Duration;

/// How long a peer that went quiet keeps receiving our streams.
pub const PEER_TIMEOUT: Duration = Duration::from_secs(10);
/// Most peers remembered per link.
pub const MAX_PEERS: usize = 8;

/// The kind of a link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkMode {
    /// Bind and answer.
    Udpin,
    /// Send to a fixed address.
    Udpout,
}

/// A parsed connection string.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LinkSpec {
    /// udpin or udpout.
    pub mode: LinkMode,
    /// The address.
    pub addr: SocketAddr,
}

impl LinkSpec {
    /// Parses `udpin:HOST:PORT` or `udpout:HOST:PORT` (`udp:` is taken as `udpin:`, like
    /// rust-mavlink's legacy alias, `udpbcast:` is refused).
    pub fn parse(s: &str) -> Result<Self, String> {
        let (scheme, rest) = s
            .split_once(':')
            .ok_or_else(|| format!("link `{s}`: expected udpin:HOST:PORT or udpout:HOST:PORT"))?;
        let mode = match scheme {
            "udpin" | "udp" => LinkMode::Udpin,
            "udpout" => LinkMode::Udpout,
            other => {
                return Err(format!(
                    "link `{s}`: `{other}` links are not supported (use udpin or udpout)"
                ))
            }
        };
        let addr = rest
            .to_socket_addrs()
            .map_err(|e| format!("link `{s}`: bad address `{rest}`: {e}"))?
            .next()
            .ok_or_else(|| format!("link `{s}`: `{rest}` resolves to nothing"))?;
        Ok(Self { mode, addr })
    }
}

impl core::fmt::Display for LinkSpec {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let m = match self.mode {
            LinkMode::Udpin => "udpin",
            LinkMode::Udpout => "udpout",
        };
        write!(f, "{m}:{}", self.addr)
    }
}

/// One open UDP link with the peers it sends to.
#[derive(Debug)]
pub struct Link {
    spec: LinkSpec,
    socket: UdpSocket,
    peers: Vec<(SocketAddr, Duration)>,
    /// Datagrams that could not be sent (counted, never fatal).
    pub send_errors: u64,
}

impl Link {
    /// Opens the socket of `spec`.
    pub fn open(spec: LinkSpec) -> Result<Self, String> {
        let bind: SocketAddr = match spec.mode {
            LinkMode::Udpin => spec.addr,
            LinkMode::Udpout if spec.addr.is_ipv4() => SocketAddr::from(([0, 0, 0, 0], 0)),
            LinkMode::Udpout => SocketAddr::from(([0u16; 8], 0)),
        };
        let socket =
            UdpSocket::bind(bind).map_err(|e| format!("link {spec}: cannot bind {bind}: {e}"))?;
        socket
            .set_nonblocking(true)
            .map_err(|e| format!("link {spec}: {e}"))?;
        Ok(Self {
            spec,
            socket,
            peers: Vec::new(),
            send_errors: 0,
        })
    }

    /// The connection string.
    pub fn spec(&self) -> &LinkSpec {
        &self.spec
    }

    /// Local address of the socket.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.socket.local_addr().ok()
    }

    /// One datagram if there is one (never blocks); remembers the sender as a peer.
    pub fn try_recv(&mut self, buf: &mut [u8], now: Duration) -> Option<usize> {
        loop {
            match self.socket.recv_from(buf) {
                Ok((n, from)) => {
                    self.note_peer(from, now);
                    return Some(n);
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                // WouldBlock, or an ICMP error reported by the OS: nothing to read now.
                Err(_) => return None,
            }
        }
    }

    fn note_peer(&mut self, from: SocketAddr, now: Duration) {
        if let Some(p) = self.peers.iter_mut().find(|p| p.0 == from) {
            p.1 = now;
            return;
        }
        if self.peers.len() >= MAX_PEERS {
            // Forget the quietest.
            if let Some(i) = (0..self.peers.len()).min_by_key(|&i| self.peers[i].1) {
                self.peers.swap_remove(i);
            }
        }
        self.peers.push((from, now));
    }

    /// Sends one datagram to the fixed destination (udpout) and every live peer.
    pub fn send(&mut self, frame: &[u8], now: Duration) {
        self.peers
            .retain(|p| now.saturating_sub(p.1) < PEER_TIMEOUT);
        let fixed = (self.spec.mode == LinkMode::Udpout).then_some(self.spec.addr);
        let targets = fixed
            .into_iter()
            .chain(self.peers.iter().map(|p| p.0).filter(|a| Some(*a) != fixed));
        for to in targets {
            if self.socket.send_to(frame, to).is_err() {
                self.send_errors += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn connection_strings() {
        let s = LinkSpec::parse("udpout:127.0.0.1:14550").unwrap();
        assert_eq!(s.mode, LinkMode::Udpout);
        assert_eq!(s.addr.port(), 14550);
        assert_eq!(s.to_string(), "udpout:127.0.0.1:14550");
        assert_eq!(
            LinkSpec::parse("udpin:0.0.0.0:14540").unwrap().mode,
            LinkMode::Udpin
        );
        assert!(LinkSpec::parse("tcpout:127.0.0.1:5760").is_err());
        assert!(LinkSpec::parse("udpout:nowhere").is_err());
        assert!(LinkSpec::parse("14550").is_err());
    }

    #[test]
    fn udpin_answers_whoever_spoke() {
        let mut link = Link::open(LinkSpec::parse("udpin:127.0.0.1:0").unwrap()).unwrap();
        let addr = link.local_addr().unwrap();
        let peer = UdpSocket::bind("127.0.0.1:0").unwrap();
        peer.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        link.send(b"before", Duration::ZERO); // nobody to send to yet
        peer.send_to(b"hello", addr).unwrap();
        let mut buf = [0u8; 64];
        let mut got = None;
        for _ in 0..200 {
            if let Some(n) = link.try_recv(&mut buf, Duration::ZERO) {
                got = Some(n);
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        assert_eq!(got, Some(5));
        link.send(b"reply", Duration::from_secs(1));
        let (n, _) = peer.recv_from(&mut buf).unwrap();
        assert_eq!(&buf[..n], b"reply");
        // After PEER_TIMEOUT of silence the peer is forgotten.
        link.send(b"late", PEER_TIMEOUT + Duration::from_secs(2));
        assert!(link.peers.is_empty());
    }
}
