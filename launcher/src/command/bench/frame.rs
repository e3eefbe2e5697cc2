//! `oats bench frame`: a 640 × 480 `rgb8` camera frame (921,600 bytes) from one process to
//! another, zero-copy over iceoryx2 against a byte-copying Unix socket, side by side in one
//! run. Each frame is written in place in the loaned sample (its every pixel, as a camera
//! would), stamped on `CLOCK_MONOTONIC` just before it is sent. Each reader stamps it twice:
//! when the frame is handed over (the zero-copy reader: the sample received; the socket reader:
//! the frame copied whole into its buffer), and once it has read a byte of every cache line of
//! it, as a detector reading the frame would (where the sample lies; in the buffer). Both hops
//! are one way, from the send. Lockstep sends the next frame
//! once the last one's answer is back; real time sends one every 1/rate s (after its answer),
//! as a camera does. The transports alternate by round, so drift on this noisy machine hits
//! both alike.

use super::{hop_stats, HopStats};
use crate::sys::child::ChildGuard;
use crate::sys::exit::Failure;
use clap::Args;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use oats_shared::clock::monotonic_ns;
use oats_shared::shutdown;
use oats_shared::MeshId;
use std::io::{Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::PathBuf;
use std::time::Duration;

/// Width of the frame, pixels.
pub const WIDTH: usize = 640;
/// Height of the frame, pixels.
pub const HEIGHT: usize = 480;
/// Bytes of its pixels (`rgb8`).
pub const PIXEL_BYTES: usize = WIDTH * HEIGHT * 3;

/// The frame on the wire: its number, when it was sent, and its pixels.
#[derive(Debug, ZeroCopySend)]
#[repr(C)]
#[type_name("oats::bench::Frame")]
pub struct Frame {
    seq: u64,
    sent_ns: u64,
    pixels: [u8; PIXEL_BYTES],
}

/// The reader's answer: which frame, when it was sent, handed over, and read.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("oats::bench::FrameAck")]
pub struct Ack {
    seq: u64,
    sent_ns: u64,
    handed_ns: u64,
    read_ns: u64,
    /// A byte of every cache line, summed: proof the reader read the pixels.
    checksum: u64,
}

const FRAMES: &str = "bench/frame/pixels";
const ACKS: &str = "bench/frame/acks";
const READY_TIMEOUT: Duration = Duration::from_secs(20);
const WARMUP: usize = 20;

#[derive(Args)]
pub struct FrameArgs {
    /// Frames of the lockstep mode per transport
    #[arg(long, short = 'n', default_value_t = 1_000)]
    frames: usize,
    /// Frames a second of the real-time mode (a camera's rate)
    #[arg(long, default_value_t = 20.0)]
    rate_hz: f64,
    /// Frames of the real-time mode per transport
    #[arg(long, default_value_t = 200)]
    realtime_frames: usize,
    /// Alternating rounds the frames are split into
    #[arg(long, default_value_t = 5)]
    rounds: usize,
    /// Print one JSON object
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct FramePeerArgs {
    #[arg(long)]
    mesh: String,
    /// The Unix socket to listen on for the copying transport
    #[arg(long)]
    socket: PathBuf,
}

/// The zero-copy ports of one side.
struct Ports<S, R>
where
    S: std::fmt::Debug + ZeroCopySend + 'static,
    R: std::fmt::Debug + ZeroCopySend + 'static,
{
    publisher: Publisher<ipc::Service, S, ()>,
    notifier: Notifier<ipc::Service>,
    subscriber: Subscriber<ipc::Service, R, ()>,
    listener: Listener<ipc::Service>,
}

fn err(what: &str) -> impl Fn(&dyn std::fmt::Debug) -> Failure + '_ {
    move |e| Failure::runtime(format!("{what}: {e:?}"))
}

/// A topic sized for one publisher and one subscriber, one sample in flight: iceoryx2's
/// defaults would preallocate 34 frames (31 MB) per publisher.
fn sized<T: std::fmt::Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<PubSub<T>, Failure> {
    node.service_builder(&ServiceName::new(name).map_err(|e| err("name")(&e))?)
        .publish_subscribe::<T>()
        .max_publishers(1)
        .max_subscribers(1)
        .subscriber_max_buffer_size(2)
        .subscriber_max_borrowed_samples(1)
        .history_size(0)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| err("frame service")(&e))
}

type PubSub<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>;

fn event(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, Failure> {
    node.service_builder(&ServiceName::new(name).map_err(|e| err("name")(&e))?)
        .event()
        .open_or_create()
        .map_err(|e| err("event service")(&e))
}

/// One side's ports: it sends `S` on `send` and reads `R` from `recv`.
fn ports<S, R>(node: &Node<ipc::Service>, send: &str, recv: &str) -> Result<Ports<S, R>, Failure>
where
    S: std::fmt::Debug + ZeroCopySend + 'static,
    R: std::fmt::Debug + ZeroCopySend + 'static,
{
    Ok(Ports {
        publisher: sized::<S>(node, send)?
            .publisher_builder()
            .max_loaned_samples(1)
            .create()
            .map_err(|e| err("publisher")(&e))?,
        notifier: event(node, send)?
            .notifier_builder()
            .create()
            .map_err(|e| err("notifier")(&e))?,
        subscriber: sized::<R>(node, recv)?
            .subscriber_builder()
            .create()
            .map_err(|e| err("subscriber")(&e))?,
        listener: event(node, recv)?
            .listener_builder()
            .create()
            .map_err(|e| err("listener")(&e))?,
    })
}

fn node(mesh: &MeshId, name: &str) -> Result<Node<ipc::Service>, Failure> {
    oats_shared::mesh::quiet_iceoryx_logs();
    let config = mesh.iceoryx_config()?;
    // Owner-only, checked: the socket lies in it.
    mesh.ensure_dir().map_err(Failure::runtime)?;
    NodeBuilder::new()
        .name(&NodeName::new(name).map_err(|e| err("node name")(&e))?)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(Failure::runtime)
}

/// Waits on `listener` until `take` gives something, or `timeout` passes.
fn wait_on<T>(
    listener: &Listener<ipc::Service>,
    timeout: Duration,
    mut take: impl FnMut() -> Result<Option<T>, Failure>,
) -> Result<Option<T>, Failure> {
    let deadline = monotonic_ns() + timeout.as_nanos() as u64;
    loop {
        if let Some(v) = take()? {
            return Ok(Some(v));
        }
        let now = monotonic_ns();
        if shutdown::requested() || now >= deadline {
            return Ok(None);
        }
        let left = Duration::from_nanos(deadline - now).min(Duration::from_millis(100));
        listener
            .timed_wait(|_| {}, left)
            .map_err(|e| err("listener")(&e))?;
    }
}

/// A byte of every 64 (every cache line) summed: the reader has the whole frame in hand.
fn checksum(pixels: &[u8]) -> u64 {
    pixels.iter().step_by(64).map(|b| u64::from(*b)).sum()
}

/// What [`checksum`] gives for a frame of one `shade`.
fn checksum_of(shade: u8) -> u64 {
    u64::from(shade) * PIXEL_BYTES.div_ceil(64) as u64
}

/// The shade of frame `seq`: never 0, so a reader of zeroed memory does not pass.
fn shade_of(seq: u64) -> u8 {
    (seq % 255) as u8 + 1
}

/// The reading side: answers every frame on both transports until stopped, each on a thread
/// of its own that blocks on its transport (neither polls).
pub fn peer(a: FramePeerArgs) -> Result<(), Failure> {
    // The bench's death, before it has even connected, ends this reader too.
    // SAFETY: prctl with an integer argument, no pointers.
    unsafe { libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) };
    let id = MeshId::new(&a.mesh).map_err(Failure::usage)?;
    let _signal = shutdown::install().map_err(Failure::runtime)?;
    let node = node(&id, "bench-frame-peer")?;
    let p: Ports<Ack, Frame> = ports(&node, ACKS, FRAMES)?;
    // The socket last: the bench connects to it as the sign that both readers are there (a
    // frame sent before the subscriber exists is delivered to no one).
    let socket = UnixListener::bind(&a.socket)
        .map_err(|e| Failure::runtime(format!("{}: {e}", a.socket.display())))?;
    // The bench gone (its socket closed, even by a SIGKILL) ends this reader too.
    let bench_gone = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let gone = bench_gone.clone();
    std::thread::spawn(move || {
        let _ = read_the_socket(&socket);
        gone.store(true, std::sync::atomic::Ordering::SeqCst);
    });
    while !shutdown::requested() && !bench_gone.load(std::sync::atomic::Ordering::SeqCst) {
        while let Some(s) = p.subscriber.receive().map_err(Failure::runtime)? {
            let handed_ns = monotonic_ns();
            let f = s.payload();
            let checksum = checksum(&f.pixels);
            let ack = Ack {
                seq: f.seq,
                sent_ns: f.sent_ns,
                handed_ns,
                read_ns: monotonic_ns(),
                checksum,
            };
            drop(s);
            p.publisher
                .loan_uninit()
                .map_err(Failure::runtime)?
                .write_payload(ack)
                .send()
                .map_err(Failure::runtime)?;
            p.notifier.notify().map_err(Failure::runtime)?;
        }
        // A signal (the bench ending it) interrupts the wait: that is the end, not an error.
        if let Err(e) = p.listener.timed_wait(|_| {}, Duration::from_millis(100)) {
            if shutdown::requested() {
                break;
            }
            return Err(err("listener")(&e));
        }
    }
    Ok(())
}

/// The copying transport's reader: each frame copied whole into its buffer, then answered.
fn read_the_socket(socket: &UnixListener) -> std::io::Result<()> {
    let (mut stream, _) = socket.accept()?;
    let mut buf = vec![0u8; 16 + PIXEL_BYTES];
    loop {
        stream.read_exact(&mut buf)?;
        let handed_ns = monotonic_ns();
        let checksum = checksum(&buf[16..]);
        let read_ns = monotonic_ns();
        let mut answer = [0u8; 40];
        answer[..16].copy_from_slice(&buf[..16]);
        answer[16..24].copy_from_slice(&handed_ns.to_le_bytes());
        answer[24..32].copy_from_slice(&read_ns.to_le_bytes());
        answer[32..].copy_from_slice(&checksum.to_le_bytes());
        stream.write_all(&answer)?;
    }
}

/// The sending side's two transports.
struct Sender {
    ports: Ports<Frame, Ack>,
    stream: UnixStream,
    /// The socket transport's frame, header and pixels.
    bytes: Vec<u8>,
    seq: u64,
}

impl Sender {
    /// One frame over iceoryx2: pixels written in place, stamped, sent; its answer.
    fn zero_copy(&mut self) -> Result<Ack, Failure> {
        self.seq += 1;
        let mut s = self
            .ports
            .publisher
            .loan_uninit()
            .map_err(Failure::runtime)?;
        let shade = shade_of(self.seq);
        let f = s.payload_mut().as_mut_ptr();
        // SAFETY: the loaned sample is a `Frame`'s memory, ours until sent; every field is
        // written before `assume_init` (the pixels byte by byte, in place, no frame on the
        // stack).
        let s = unsafe {
            std::ptr::addr_of_mut!((*f).pixels)
                .cast::<u8>()
                .write_bytes(shade, PIXEL_BYTES);
            std::ptr::addr_of_mut!((*f).seq).write(self.seq);
            std::ptr::addr_of_mut!((*f).sent_ns).write(monotonic_ns());
            s.assume_init()
        };
        s.send().map_err(Failure::runtime)?;
        self.ports.notifier.notify().map_err(Failure::runtime)?;
        let seq = self.seq;
        let sub = &self.ports.subscriber;
        let ack = wait_on(&self.ports.listener, READY_TIMEOUT, || {
            while let Some(a) = sub.receive().map_err(Failure::runtime)? {
                if a.payload().seq == seq {
                    return Ok(Some(*a.payload()));
                }
            }
            Ok(None)
        })?;
        let ack = ack.ok_or_else(|| Failure::runtime("the reader stopped answering frames"))?;
        check(&ack, shade)?;
        Ok(ack)
    }

    /// One frame over the socket: pixels written into the buffer, stamped, written; its
    /// answer.
    fn copied(&mut self) -> Result<Ack, Failure> {
        self.seq += 1;
        let shade = shade_of(self.seq);
        self.bytes[16..].fill(shade);
        self.bytes[..8].copy_from_slice(&self.seq.to_le_bytes());
        self.bytes[8..16].copy_from_slice(&monotonic_ns().to_le_bytes());
        self.stream
            .write_all(&self.bytes)
            .map_err(Failure::runtime)?;
        let mut answer = [0u8; 40];
        self.stream
            .read_exact(&mut answer)
            .map_err(Failure::runtime)?;
        let word = |i: usize| u64::from_le_bytes(answer[i..i + 8].try_into().unwrap());
        let ack = Ack {
            seq: word(0),
            sent_ns: word(8),
            handed_ns: word(16),
            read_ns: word(24),
            checksum: word(32),
        };
        if ack.seq != self.seq {
            return Err(Failure::runtime(format!(
                "socket answer for frame {}, not {}",
                ack.seq, self.seq
            )));
        }
        check(&ack, shade)?;
        Ok(ack)
    }
}

/// The reader saw the pixels sent (a byte of every cache line).
fn check(ack: &Ack, shade: u8) -> Result<(), Failure> {
    let want = checksum_of(shade);
    if ack.checksum != want {
        return Err(Failure::runtime(format!(
            "frame {}: the reader summed {} where the frame holds {want}",
            ack.seq, ack.checksum
        )));
    }
    Ok(())
}

/// A transport's hops: to the frame handed over, and to it read.
#[derive(Debug, Clone, serde::Serialize)]
struct Hops {
    handed: HopStats,
    read: HopStats,
}

/// `n` frames in `rounds`, alternating the transports, one every `period` (none: lockstep):
/// the zero-copy hops, the socket's.
fn measure(
    s: &mut Sender,
    n: usize,
    rounds: usize,
    period: Option<Duration>,
) -> Result<(Hops, Hops), Failure> {
    let (mut zero, mut copy) = ((Vec::new(), Vec::new()), (Vec::new(), Vec::new()));
    for round in 0..rounds {
        let warm = if round == 0 { WARMUP } else { 0 };
        // n split over the rounds, the first ones taking the remainder.
        let this_round = n / rounds + usize::from(round < n % rounds);
        for (into, zero_copy) in [(&mut zero, true), (&mut copy, false)] {
            for i in 0..this_round + warm {
                let t0 = std::time::Instant::now();
                let ack = if zero_copy {
                    s.zero_copy()?
                } else {
                    s.copied()?
                };
                if i >= warm {
                    into.0.push(ack.handed_ns.saturating_sub(ack.sent_ns));
                    into.1.push(ack.read_ns.saturating_sub(ack.sent_ns));
                }
                if let Some(p) = period {
                    std::thread::sleep(p.saturating_sub(t0.elapsed()));
                }
                if shutdown::requested() {
                    return Err(Failure::runtime("interrupted"));
                }
            }
        }
    }
    let hops = |(handed, read): (Vec<u64>, Vec<u64>)| Hops {
        handed: hop_stats(handed),
        read: hop_stats(read),
    };
    Ok((hops(zero), hops(copy)))
}

pub fn bench(a: FrameArgs) -> Result<(), Failure> {
    let period = (a.rate_hz > 0.0)
        .then(|| Duration::try_from_secs_f64(1.0 / a.rate_hz).ok())
        .flatten()
        .filter(|p| *p <= Duration::from_secs(10));
    let Some(period) = period else {
        return Err(Failure::usage(format!(
            "--rate-hz {}: expected a rate of 0.1 to any Hz",
            a.rate_hz
        )));
    };
    if a.frames == 0 || a.realtime_frames == 0 || a.rounds == 0 {
        return Err(Failure::usage(
            "need --frames, --realtime-frames and --rounds >= 1",
        ));
    }
    let _signal = shutdown::install().map_err(Failure::runtime)?;
    let id = MeshId::unique("bench-frame");
    // In the mesh's own folder (the user's alone), removed with it.
    let socket = id.root_dir().join("frame.sock");
    let result = (|| {
        let node = node(&id, "bench-frame")?;
        let ports: Ports<Frame, Ack> = ports(&node, FRAMES, ACKS)?;
        let args: Vec<String> = vec![
            "bench".into(),
            "frame-peer".into(),
            "--mesh".into(),
            id.to_string(),
            "--socket".into(),
            socket.to_string_lossy().into_owned(),
        ];
        let _peer = ChildGuard::spawn_self(&args)
            .map_err(|e| Failure::runtime(format!("start the reading peer: {e}")))?;
        let until = std::time::Instant::now() + READY_TIMEOUT;
        let stream = loop {
            match UnixStream::connect(&socket) {
                Ok(s) => break s,
                Err(_) if std::time::Instant::now() < until => {
                    std::thread::sleep(Duration::from_millis(10))
                }
                Err(e) => return Err(Failure::runtime(format!("{}: {e}", socket.display()))),
            }
        };
        let mut s = Sender {
            ports,
            stream,
            bytes: vec![0u8; 16 + PIXEL_BYTES],
            seq: 0,
        };
        let lockstep = measure(&mut s, a.frames, a.rounds.min(a.frames), None)?;
        let realtime = measure(
            &mut s,
            a.realtime_frames,
            a.rounds.min(a.realtime_frames),
            Some(period),
        )?;
        Ok((lockstep, realtime))
    })();
    // The mesh's folder, the socket in it.
    id.remove_files();
    let ((lz, lc), (rz, rc)) = result?;
    if a.json {
        println!(
            "{}",
            serde_json::json!({
                "frame_bytes": std::mem::size_of::<Frame>(),
                "lockstep": {"zero_copy": lz, "unix_socket": lc},
                "realtime": {"rate_hz": a.rate_hz, "zero_copy": rz, "unix_socket": rc},
            })
        );
        return Ok(());
    }
    println!(
        "camera frame hop, {WIDTH} x {HEIGHT} rgb8 ({} bytes a sample), one way: to the frame handed over | to every cache line of it read",
        std::mem::size_of::<Frame>()
    );
    println!(
        "{:<22} {:>9} {:>9} {:>9} | {:>9} {:>9} {:>9} {:>7}",
        "", "p50 µs", "p99 µs", "max µs", "p50 µs", "p99 µs", "max µs", "frames"
    );
    for (name, h) in [
        ("lockstep, zero-copy", &lz),
        ("lockstep, unix socket", &lc),
        ("real time, zero-copy", &rz),
        ("real time, unix socket", &rc),
    ] {
        let (a, b) = (&h.handed, &h.read);
        println!(
            "{name:<22} {:>9.1} {:>9.1} {:>9.1} | {:>9.1} {:>9.1} {:>9.1} {:>7}",
            a.p50_us, a.p99_us, a.max_us, b.p50_us, b.p99_us, b.max_us, a.samples
        );
    }
    Ok(())
}
