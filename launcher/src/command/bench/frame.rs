//! `oats bench frame`: a 640 × 480 `rgb8` camera frame (921,600 bytes) from one process to
//! another, zero-copy over iceoryx2 against a byte-copying Unix socket, side by side in one
//! run. Each frame is written in place in the loaned sample (its every pixel, as a camera
//! would), stamped on `CLOCK_MONOTONIC` just before it is sent; the reader stamps it when the
//! whole frame is in its hands (the zero-copy reader: the sample received, read in place; the
//! socket reader: the last byte copied into its buffer) and sends both stamps back. A hop is
//! the difference, one way. Lockstep sends the next frame once the last one's answer is back;
//! real time sends one every 1/rate s whatever, as a camera does. The transports alternate by
//! round, so drift on this noisy machine hits both alike.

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

/// The reader's answer: which frame, when it was sent, when it was in hand.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("oats::bench::FrameAck")]
pub struct Ack {
    seq: u64,
    sent_ns: u64,
    received_ns: u64,
    /// A byte of every row, summed: proof the reader read the pixels where they lie.
    checksum: u64,
}

const FRAMES: &str = "bench/frame/pixels";
const ACKS: &str = "bench/frame/acks";
const READY_TIMEOUT: Duration = Duration::from_secs(20);
const WARMUP: usize = 20;

#[derive(Args)]
pub struct FrameArgs {
    /// Frames per transport and mode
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
    std::fs::create_dir_all(mesh.root_dir()).map_err(Failure::runtime)?;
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

/// A byte of every row, summed.
fn checksum(pixels: &[u8]) -> u64 {
    pixels
        .chunks_exact(WIDTH * 3)
        .map(|row| u64::from(row[0]))
        .sum()
}

/// The reading side: answers every frame on both transports until stopped, each on a thread
/// of its own that blocks on its transport (neither polls).
pub fn peer(a: FramePeerArgs) -> Result<(), Failure> {
    let id = MeshId::new(&a.mesh).map_err(Failure::usage)?;
    let _signal = shutdown::install().map_err(Failure::runtime)?;
    let node = node(&id, "bench-frame-peer")?;
    let p: Ports<Ack, Frame> = ports(&node, ACKS, FRAMES)?;
    // The socket last: the bench connects to it as the sign that both readers are there (a
    // frame sent before the subscriber exists is delivered to no one).
    let socket = UnixListener::bind(&a.socket)
        .map_err(|e| Failure::runtime(format!("{}: {e}", a.socket.display())))?;
    // Detached: it ends with the process (its stream closes when the bench's does).
    std::thread::spawn(move || read_the_socket(&socket));
    while !shutdown::requested() {
        while let Some(s) = p.subscriber.receive().map_err(Failure::runtime)? {
            let received_ns = monotonic_ns();
            let f = s.payload();
            let ack = Ack {
                seq: f.seq,
                sent_ns: f.sent_ns,
                received_ns,
                checksum: checksum(&f.pixels),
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
        let received_ns = monotonic_ns();
        let mut answer = [0u8; 32];
        answer[..16].copy_from_slice(&buf[..16]);
        answer[16..24].copy_from_slice(&received_ns.to_le_bytes());
        answer[24..].copy_from_slice(&checksum(&buf[16..]).to_le_bytes());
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
        let shade = self.seq as u8;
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
        let shade = self.seq as u8;
        self.bytes[16..].fill(shade);
        self.bytes[..8].copy_from_slice(&self.seq.to_le_bytes());
        self.bytes[8..16].copy_from_slice(&monotonic_ns().to_le_bytes());
        self.stream
            .write_all(&self.bytes)
            .map_err(Failure::runtime)?;
        let mut answer = [0u8; 32];
        self.stream
            .read_exact(&mut answer)
            .map_err(Failure::runtime)?;
        let word = |i: usize| u64::from_le_bytes(answer[i..i + 8].try_into().unwrap());
        let ack = Ack {
            seq: word(0),
            sent_ns: word(8),
            received_ns: word(16),
            checksum: word(24),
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

/// The reader saw the pixels sent (every row's first byte).
fn check(ack: &Ack, shade: u8) -> Result<(), Failure> {
    let want = u64::from(shade) * HEIGHT as u64;
    if ack.checksum != want {
        return Err(Failure::runtime(format!(
            "frame {}: the reader summed {} where the frame holds {want}",
            ack.seq, ack.checksum
        )));
    }
    Ok(())
}

/// A transport's hops, µs.
#[derive(Debug, Clone, serde::Serialize)]
struct Stats {
    p50_us: f64,
    p99_us: f64,
    max_us: f64,
    frames: usize,
}

fn stats(mut ns: Vec<u64>) -> Stats {
    ns.sort_unstable();
    let q = |p: f64| ns[((ns.len() - 1) as f64 * p).round() as usize] as f64 / 1e3;
    Stats {
        p50_us: q(0.5),
        p99_us: q(0.99),
        max_us: q(1.0),
        frames: ns.len(),
    }
}

/// `n` frames in `rounds`, alternating the transports, one every `period` (none: lockstep).
fn measure(
    s: &mut Sender,
    n: usize,
    rounds: usize,
    period: Option<Duration>,
) -> Result<(Stats, Stats), Failure> {
    let (mut zero, mut copy) = (Vec::new(), Vec::new());
    let per_round = n.div_ceil(rounds);
    for round in 0..rounds {
        let warm = if round == 0 { WARMUP } else { 0 };
        for (into, zero_copy) in [(&mut zero, true), (&mut copy, false)] {
            for i in 0..per_round + warm {
                let t0 = std::time::Instant::now();
                let ack = if zero_copy {
                    s.zero_copy()?
                } else {
                    s.copied()?
                };
                if i >= warm {
                    into.push(ack.received_ns.saturating_sub(ack.sent_ns));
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
    Ok((stats(zero), stats(copy)))
}

pub fn bench(a: FrameArgs) -> Result<(), Failure> {
    if a.frames == 0
        || a.realtime_frames == 0
        || a.rounds == 0
        || !(a.rate_hz > 0.0 && a.rate_hz.is_finite())
    {
        return Err(Failure::usage(
            "need --frames, --realtime-frames, --rounds >= 1 and --rate-hz > 0",
        ));
    }
    let _signal = shutdown::install().map_err(Failure::runtime)?;
    let id = MeshId::unique("bench-frame");
    let socket = std::env::temp_dir().join(format!("oats-bench-frame-{}.sock", std::process::id()));
    let _ = std::fs::remove_file(&socket);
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
        let lockstep = measure(&mut s, a.frames, a.rounds, None)?;
        let period = Duration::from_secs_f64(1.0 / a.rate_hz);
        let realtime = measure(
            &mut s,
            a.realtime_frames,
            a.rounds.min(a.realtime_frames),
            Some(period),
        )?;
        Ok((lockstep, realtime))
    })();
    id.remove_files();
    let _ = std::fs::remove_file(&socket);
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
        "camera frame hop, {WIDTH} x {HEIGHT} rgb8 ({} bytes a sample), one way, reader to its last byte",
        std::mem::size_of::<Frame>()
    );
    println!(
        "{:<22} {:>10} {:>10} {:>10} {:>8}",
        "", "p50 µs", "p99 µs", "max µs", "frames"
    );
    for (name, st) in [
        ("lockstep, zero-copy", &lz),
        ("lockstep, unix socket", &lc),
        ("real time, zero-copy", &rz),
        ("real time, unix socket", &rc),
    ] {
        println!(
            "{name:<22} {:>10.1} {:>10.1} {:>10.1} {:>8}",
            st.p50_us, st.p99_us, st.max_us, st.frames
        );
    }
    Ok(())
}
