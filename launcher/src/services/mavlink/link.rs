//! The UDP link to the autopilot: one socket address, one system and component.
//!
//! Until the autopilot is known the bridge listens on `afcs.address` and takes the first
//! HEARTBEAT of an autopilot of the mission's kind. With `afcs.autopilot_address` set, the
//! autopilot's socket (below) is there from the start, so not even a flood before the first
//! heartbeat can crowd it out. From then on the autopilot has a socket of its own: a second socket on the
//! same port (SO_REUSEPORT, so only this user's processes can share it), connected to the
//! autopilot's address. The kernel gives a connected socket every datagram of its peer and no
//! other, so a flood from elsewhere fills the listener's buffer, not the autopilot's: the
//! setpoint stream never waits behind it. The listener is still read, a bounded number of
//! datagrams a pass, to count what came from elsewhere; nothing from elsewhere is ever
//! decoded once the autopilot is bound, nor answered.

use crate::sys::exit::Failure;
use mavlink::{MavlinkVersion, SigningData};
use oats_afcs_bridge::engage::Autopilot;
use oats_afcs_bridge::mavlink_codec::{decode, Frame, Ids, Outbound, Rejected, SigningKey};
use socket2::{Domain, Protocol, Socket, Type};
use std::io::ErrorKind;
use std::net::{SocketAddr, SocketAddrV4, UdpSocket};

/// Datagrams read from the listener in one pass (the rest wait, or overflow its buffer).
const LISTENER_PER_PASS: usize = 64;
/// Datagrams read from the autopilot's socket in one pass (it sends ~100 a second).
const AUTOPILOT_PER_PASS: usize = 256;

/// Which autopilot the link is bound to: its address, ids, and the version it speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Binding {
    pub address: SocketAddrV4,
    pub ids: Ids,
    pub version: MavlinkVersion,
}

/// What the link took and refused.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counts {
    /// Frames of the autopilot taken.
    pub frames: u64,
    /// Datagrams from the autopilot's address with no valid frame.
    pub malformed: u64,
    /// Datagrams from another address than the autopilot's.
    pub foreign_address: u64,
    /// Valid frames of another system or component.
    pub foreign_system: u64,
    /// Frames without a valid signature (signing on).
    pub unsigned: u64,
}

pub struct Link {
    listen_at: SocketAddrV4,
    listener: UdpSocket,
    autopilot: Option<(UdpSocket, Binding)>,
    pinned: Option<SocketAddrV4>,
    /// With a pinned address, before its first heartbeat: the socket connected to it.
    pinned_socket: Option<UdpSocket>,
    kind: Autopilot,
    out: Outbound,
    signing: Option<SigningData>,
    pub counts: Counts,
}

/// A UDP socket on `at` that this user's other sockets may share (SO_REUSEPORT).
fn shared_socket(at: SocketAddrV4) -> std::io::Result<Socket> {
    let s = Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP))?;
    s.set_reuse_port(true)?;
    s.set_nonblocking(true)?;
    s.bind(&SocketAddr::V4(at).into())?;
    Ok(s)
}

impl Link {
    /// Listens on `listen_at` for an autopilot of `kind` (from `pinned` only, if set); a
    /// restarted bridge goes on with the autopilot it was bound to (`resumed`).
    pub fn open(
        listen_at: SocketAddrV4,
        pinned: Option<SocketAddrV4>,
        kind: Autopilot,
        out: Outbound,
        key: Option<&SigningKey>,
        resumed: Option<Binding>,
    ) -> Result<Link, Failure> {
        let listener = shared_socket(listen_at)
            .map_err(|e| Failure::runtime(format!("afcs.address udpin:{listen_at}: {e}")))?;
        let out = match key {
            Some(k) => out.signed(k),
            None => out,
        };
        let mut link = Link {
            listen_at,
            listener: listener.into(),
            autopilot: None,
            pinned,
            pinned_socket: None,
            kind,
            out,
            signing: key.map(SigningKey::data),
            counts: Counts::default(),
        };
        if let Some(b) = resumed.filter(|b| pinned.is_none_or(|p| p == b.address)) {
            link.bind(b)?;
        } else if let Some(p) = pinned {
            link.pinned_socket = Some(link.connected_to(p)?);
        }
        Ok(link)
    }

    pub fn binding(&self) -> Option<Binding> {
        self.autopilot.as_ref().map(|(_, b)| *b)
    }

    /// The encoder, to make frames to send.
    pub fn out(&mut self) -> &mut Outbound {
        &mut self.out
    }

    /// A socket on our port that hears `peer` only.
    fn connected_to(&self, peer: SocketAddrV4) -> Result<UdpSocket, Failure> {
        let socket = shared_socket(self.listen_at)
            .and_then(|s| s.connect(&SocketAddr::V4(peer).into()).map(|_| s))
            .map_err(|e| {
                Failure::runtime(format!(
                    "afcs.address udpin:{}: a socket for the autopilot at {peer}: {e}",
                    self.listen_at
                ))
            })?;
        Ok(socket.into())
    }

    fn bind(&mut self, b: Binding) -> Result<(), Failure> {
        let socket = match self.pinned_socket.take() {
            Some(s) => s,
            None => self.connected_to(b.address)?,
        };
        self.out.target = b.ids;
        self.out.speak(b.version);
        self.autopilot = Some((socket, b));
        Ok(())
    }

    /// Reads what came since the last pass and gives each frame of the autopilot to `take`.
    /// Returns the binding made in this pass, if the autopilot was heard for the first time.
    pub fn receive(&mut self, mut take: impl FnMut(Frame)) -> Result<Option<Binding>, Failure> {
        let mut buf = [0u8; 2048];
        let mut bound_now = None;
        if self.autopilot.is_none() {
            bound_now = self.listen_for_the_autopilot(&mut buf, &mut take)?;
        }
        // Out while it is read, so that the frames can be taken by `self`.
        if let Some((socket, b)) = self.autopilot.take() {
            for _ in 0..AUTOPILOT_PER_PASS {
                match socket.recv_from(&mut buf) {
                    // A datagram queued before the socket was connected may be another's.
                    Ok((_, from)) if from != SocketAddr::V4(b.address) => {
                        self.counts.foreign_address += 1
                    }
                    Ok((n, _)) => self.take_frames(&buf[..n], Some(b.ids), &mut take),
                    Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                    // ICMP errors (the autopilot's port closed) come back on a connected
                    // socket; the link's silence tells the rest.
                    Err(_) => {}
                }
            }
            self.autopilot = Some((socket, b));
            self.count_the_others(&mut buf, b.address);
        }
        Ok(bound_now)
    }

    /// Before the autopilot is known: the first HEARTBEAT of an autopilot of our kind, from the
    /// pinned address if there is one, binds the link.
    fn listen_for_the_autopilot(
        &mut self,
        buf: &mut [u8; 2048],
        take: &mut impl FnMut(Frame),
    ) -> Result<Option<Binding>, Failure> {
        if let Some(p) = self.pinned {
            self.count_the_others(buf, p);
        }
        let (source, reads) = match &self.pinned_socket {
            Some(s) => (s, AUTOPILOT_PER_PASS),
            None => (&self.listener, LISTENER_PER_PASS),
        };
        let source = source
            .try_clone()
            .map_err(|e| Failure::runtime(format!("the autopilot's socket: {e}")))?;
        for _ in 0..reads {
            let (n, from) = match source.recv_from(buf) {
                Ok((n, SocketAddr::V4(from))) => (n, from),
                Ok(_) => {
                    self.counts.foreign_address += 1;
                    continue;
                }
                Err(_) => break,
            };
            if self.pinned.is_some_and(|p| p != from) {
                self.counts.foreign_address += 1;
                continue;
            }
            let frames = decode(&buf[..n], self.kind, None, self.signing.as_ref());
            let first = frames.iter().find_map(|f| f.as_ref().ok()).cloned();
            let Some(first) = first else {
                self.count_rejections(&frames);
                continue;
            };
            let b = Binding {
                address: from,
                ids: first.ids,
                version: first.version,
            };
            self.bind(b)?;
            self.counts.frames += 1;
            take(first);
            return Ok(Some(b));
        }
        Ok(None)
    }

    fn take_frames(&mut self, datagram: &[u8], ids: Option<Ids>, take: &mut impl FnMut(Frame)) {
        let frames = decode(datagram, self.kind, ids, self.signing.as_ref());
        self.count_rejections(&frames);
        for frame in frames.into_iter().flatten() {
            self.counts.frames += 1;
            self.out.heard_version(frame.version);
            take(frame);
        }
    }

    fn count_rejections(&mut self, frames: &[Result<Frame, Rejected>]) {
        for f in frames {
            match f {
                Ok(_) => {}
                Err(Rejected::Malformed) => self.counts.malformed += 1,
                Err(Rejected::OtherSystem) => self.counts.foreign_system += 1,
                Err(Rejected::Unsigned) => self.counts.unsigned += 1,
                // Frames before the autopilot's first heartbeat: nothing to take yet.
                Err(Rejected::Unbound) => {}
            }
        }
    }

    /// Counts, never decodes, a bounded number of the datagrams from elsewhere.
    fn count_the_others(&mut self, buf: &mut [u8; 2048], autopilot: SocketAddrV4) {
        for _ in 0..LISTENER_PER_PASS {
            match self.listener.recv_from(buf) {
                // Queued before the autopilot had its own socket: already old.
                Ok((_, from)) if from == SocketAddr::V4(autopilot) => {}
                Ok(_) => self.counts.foreign_address += 1,
                Err(_) => break,
            }
        }
    }

    /// Sends `bytes` to the autopilot (nothing before it is known). A lost datagram is the
    /// link's nature; the next period sends again.
    pub fn send(&self, bytes: &[u8]) {
        if let Some((socket, _)) = &self.autopilot {
            let _ = socket.send(bytes);
        }
    }

    /// The version spoken to the autopilot (0 before it is known).
    pub fn version(&self) -> u32 {
        match (&self.autopilot, self.out.version()) {
            (None, _) => 0,
            (Some(_), MavlinkVersion::V1) => 1,
            (Some(_), MavlinkVersion::V2) => 2,
        }
    }
}
