//! The sensor's noise: a small offset per pixel and channel, from a hash of the frame's seed
//! and the pixel's index, so a frame is the same bit for bit whenever it is rendered again
//! (lockstep missions are reproducible) and two frames differ.

/// SplitMix64's finaliser: a well-mixed 64-bit hash of `x`.
pub fn mix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^ (x >> 31)
}

/// Three offsets in `-amplitude..=amplitude` (one per channel) for pixel `index` of the frame
/// seeded `seed`; roughly triangular (the sum of two uniforms), as a sensor's read noise is
/// more often small than large.
pub fn offsets(seed: u64, index: u64, amplitude: u8) -> [i16; 3] {
    if amplitude == 0 {
        return [0; 3];
    }
    let h = mix(seed ^ index.wrapping_mul(0x2545_f491_4f6c_dd1d));
    let span = u64::from(amplitude) + 1;
    let one = |k: u32| {
        let a = (h >> (k * 10)) & 0x1f;
        let b = (h >> (k * 10 + 5)) & 0x1f;
        // Two uniforms in 0..32, summed: 0..62, centred on 31.
        ((a + b) as i64 - 31) * span as i64 / 32
    };
    [one(0) as i16, one(1) as i16, one(2) as i16]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_noise_is_bounded_centred_repeatable_and_differs_between_frames() {
        let mut sum = 0i64;
        for i in 0..10_000u64 {
            let o = offsets(7, i, 8);
            assert!(o.iter().all(|v| v.abs() <= 8), "{o:?}");
            assert_eq!(o, offsets(7, i, 8));
            sum += o.iter().map(|v| i64::from(*v)).sum::<i64>();
        }
        assert!(sum.abs() < 3_000, "mean off centre: {sum}");
        let differ = (0..100u64)
            .filter(|i| offsets(7, *i, 8) != offsets(8, *i, 8))
            .count();
        assert!(differ > 80, "{differ}");
        assert_eq!(offsets(7, 3, 0), [0, 0, 0]);
    }
}
