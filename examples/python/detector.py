"""A detector of one's own: takes the Rust detector's place in a mission whose file says
`[camera] model = "rendered"` and `[detector] source = "external"`. It reads each camera frame
as a numpy array where the frame lies in shared memory (no copy), finds the target's red, keeps
the largest 4-connected blob, puts its roof's pixels on the roof's plane through the frame's own
pose and intrinsics, and publishes the fix as the tick's `target_observation`, its noise figure a
pixel's footprint at the slant range. Between frames it holds its last fix, the noise figure
grown by how far the target can have gone since. The same steps as the Rust detector
(`services/camera/src/detect.rs`), in numpy only.

    python detector.py RUN_FOLDER

Start the mission with `oats start MISSION --wait-external`; the detector ends with the mission
and prints, as JSON, the ticks it answered, the frames it read and found the target in, whether
every frame was read in place, and its detection time per frame.
"""

import argparse
import json
import sys
import time

import numpy as np

import oats_node
from oats_node import oats

# Of a blob, the pixels of at least this share of its brightest red are its roof's: the roof
# faces up and is lit most; the walls a camera off to the side sees are darker and lie below the
# roof's plane.
ROOF_SHARE = 0.85


def target_mask(px):
    """Where a frame is the target's colour: red well above green and blue, whatever the light."""
    r = px[:, :, 0].astype(np.int16)
    g = px[:, :, 1].astype(np.int16)
    b = px[:, :, 2].astype(np.int16)
    return (r >= 60) & (r >= 2 * g + 20) & (r >= 2 * b + 20)


def largest_blob(mask):
    """The (rows, columns) of the largest 4-connected blob of `mask`, or None."""
    rows, cols = np.nonzero(mask)
    if rows.size == 0:
        return None
    width = mask.shape[1]
    starts = (rows * width + cols).tolist()  # in raster order, as the Rust detector floods
    unseen = set(starts)
    best = []
    for start in starts:
        if start not in unseen:
            continue
        unseen.remove(start)
        blob, stack = [start], [start]
        while stack:
            i = stack.pop()
            u = i % width
            for j in (i - width, i + width, i - 1 if u > 0 else -1, i + 1 if u + 1 < width else -1):
                if j in unseen:
                    unseen.remove(j)
                    blob.append(j)
                    stack.append(j)
        if len(blob) > len(best):
            best = blob
    best = np.array(best)
    return best // width, best % width


def rotation(w, x, y, z):
    """The rotation matrix of the unit quaternion (w, x, y, z)."""
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def on_plane(frame, rows, cols, height):
    """Where the rays through pixels (rows, cols) of `frame` meet the plane z = `height`: the
    points that do, world metres."""
    camera = np.array([(cols + 0.5 - frame.cx) / frame.fx,
                       (rows + 0.5 - frame.cy) / frame.fy,
                       np.ones(rows.size)])
    rays = rotation(*frame.attitude) @ camera
    rays /= np.linalg.norm(rays, axis=0)
    origin = np.array([frame.position.x, frame.position.y, frame.position.z])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (height - origin[2]) / rays[2]
    meets = (np.abs(rays[2]) > 1e-9) & (t > 0)
    return (origin[:, None] + rays * t)[:, meets].T


def invalid(frame):
    """Why `frame` cannot be looked at (the checks the Rust reader makes of a frame), or None."""
    norm = float(np.linalg.norm(frame.attitude))
    numbers = [frame.fx, frame.fy, frame.cx, frame.cy, frame.position.x, frame.position.y,
               frame.position.z, *frame.attitude]
    if not all(np.isfinite(numbers)):
        return "a pose or intrinsics that are not finite"
    if abs(norm - 1.0) > 1e-6:
        return f"an attitude of norm {norm}"
    if frame.fx <= 0 or frame.fy <= 0:
        return f"focal lengths {frame.fx}, {frame.fy}"
    if frame.width == 0 or frame.height == 0 or frame.width * frame.height * 3 > len(frame.pixels):
        return f"{frame.width} x {frame.height} pixels in {len(frame.pixels)} bytes"
    if not (0 <= frame.cx <= frame.width and 0 <= frame.cy <= frame.height):
        return f"a principal point ({frame.cx}, {frame.cy}) outside the image"
    return None


def detect(frame, px, target):
    """The fix (x, y, sigma) of the target in `frame` (its pixels `px`), or None."""
    blob = largest_blob(target_mask(px))
    if blob is None:
        return None
    rows, cols = blob
    red = px[rows, cols, 0].astype(float)
    roof = red >= ROOF_SHARE * red.max()
    points = on_plane(frame, rows[roof], cols[roof], target["roof_m"])
    if len(points) < 4:  # too few of the roof's pixels meet its plane: all of the blob's
        points = on_plane(frame, rows, cols, target["roof_m"])
    if len(points) == 0:
        return None
    ground = points.mean(axis=0)
    spread = np.cov(points[:, :2].T, bias=True)
    length_m = float(np.sqrt(12.0 * max(np.linalg.eigvalsh(spread).max(), 0.0)))
    slant_m = float(np.linalg.norm(ground - [frame.position.x, frame.position.y, frame.position.z]))
    # The camera model's pixel: the field of view over the pixels across.
    pixel_rad = 2.0 * np.arctan(frame.width / 2.0 / frame.fx) / frame.width
    if length_m / (slant_m * pixel_rad) < target["min_length_px"]:
        return None  # too short to be told from a speck: out of range
    short_by = max(target["length_m"] - length_m, 0.0)
    return float(ground[0]), float(ground[1]), slant_m * pixel_rad + short_by / 2.0


class Hold:
    """The last frame's observation, held between frames."""

    def __init__(self, reach_per_tick_m):
        self.last = None  # (tick, visible, x, y, sigma)
        self.reach_per_tick_m = reach_per_tick_m

    def observation(self, tick, exposed, fix):
        obs = oats.TargetObservation()
        if exposed:
            self.last = (tick, fix is not None) + (fix or (0.0, 0.0, 0.0))
            held = self.last
        elif self.last is not None:
            held = self.last
        else:
            held = (tick, False, 0.0, 0.0, 0.0)
        last_tick, visible, x, y, sigma = held
        obs.visible = int(visible)
        obs.position = oats.Vec2(x, y)
        obs.noise_std_m = sigma + visible * (tick - last_tick) * self.reach_per_tick_m
        return obs


def main():
    args = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    args.add_argument("run_folder", nargs="?")
    a = args.parse_args()
    folder = oats_node.run_folder(a.run_folder, "detector.py")
    flown = oats_node.mission(folder)
    derived = flown["derived"]
    every = derived["frame_every_ticks"]
    target = {
        "roof_m": derived["target_roof_m"],
        "length_m": derived["target_length_m"],
        "min_length_px": flown["mission"]["camera"]["min_target_px"],
    }
    hold = Hold(derived["reach_per_tick_m"])
    mesh = oats_node.Mesh(folder)
    frames = mesh.subscriber("camera_frame")
    frame_woken = mesh.listener("camera_frame")
    read = {"frames": 0, "found": 0, "in_place": 0, "rejected": 0, "no_frame": 0,
            "detect_ms": []}
    # A frame newer than the tick being answered: in real time the camera may skip a frame's
    # tick (a render over the tick); that tick is answered without a frame, and the frame kept
    # for its own tick.
    ahead = []

    def frame_of(tick):
        """The sample of the frame of `tick`, or None when the camera skipped it."""
        if ahead and ahead[0].payload().contents.header.tick > tick:
            return None
        if ahead and ahead[0].payload().contents.header.tick == tick:
            sample = ahead.pop()
        else:
            for old in ahead:  # its tick was never asked for
                old.delete()
            ahead.clear()
            # An older frame (a repeat the camera sent again) is skipped.
            sample = mesh.next_sample(frames, frame_woken,
                                      lambda s: s.payload().contents.header.tick >= tick)
        if sample.payload().contents.header.tick > tick:
            ahead.append(sample)
            return None
        return sample

    def look(sample):
        """The fix in the frame of `sample` (None: not found), its memory handed back after."""
        try:
            frame = sample.payload().contents
            why = invalid(frame)
            if why is not None:
                read["rejected"] += 1
                print(f"detector.py: tick {frame.header.tick}: a frame with {why}: not looked at",
                      file=sys.stderr)
                return None
            px = oats_node.pixels(sample)
            read["frames"] += 1
            read["in_place"] += oats_node.in_place(px, sample)
            began = time.perf_counter()
            fix = detect(frame, px, target)
            read["detect_ms"].append((time.perf_counter() - began) * 1e3)
            read["found"] += fix is not None
            return fix
        finally:
            sample.delete()

    def observe(truth):
        tick = truth.header.tick
        if tick % every:
            return hold.observation(tick, False, None)
        sample = frame_of(tick)
        if sample is None:
            read["no_frame"] += 1
            return hold.observation(tick, False, None)
        return hold.observation(tick, True, look(sample))

    answered = mesh.answer("target_truth", "target_observation", observe)
    for sample in ahead:
        sample.delete()
    mesh.close()
    ms = sorted(read["detect_ms"]) or [float("nan")]
    print(json.dumps({
        "answered": len(answered),
        "first": answered[:1],
        "last": answered[-1:],
        "frames": read["frames"],
        "found": read["found"],
        "rejected": read["rejected"],
        "ticks_without_frame": read["no_frame"],
        "read_in_place": read["frames"] > 0 and read["in_place"] == read["frames"],
        "detect_ms_p50": ms[len(ms) // 2],
        "detect_ms_p99": ms[min(len(ms) - 1, int(0.99 * len(ms)))],
    }))


if __name__ == "__main__":
    main()
