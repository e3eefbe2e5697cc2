//! The plant's checkpoint on disk: two slots used in turn (by tick parity), each
//! `tick | checkpoint | CRC-32`, so a plant killed in the middle of a write leaves the other
//! slot whole, and a restarted plant resumes from the newest whole one.

use crate::Checkpoint;

/// Bytes of one slot.
pub const SLOT: usize = 8 + Checkpoint::LEN + 4;

/// Where tick `tick`'s checkpoint goes (byte offset) and its bytes.
pub fn encode(tick: u64, c: &Checkpoint) -> (u64, Vec<u8>) {
    let mut slot = Vec::with_capacity(SLOT);
    slot.extend_from_slice(&tick.to_le_bytes());
    slot.extend_from_slice(&c.to_bytes());
    let crc = crc32fast::hash(&slot);
    slot.extend_from_slice(&crc.to_le_bytes());
    ((tick % 2) * SLOT as u64, slot)
}

/// The newest whole checkpoint in a slot file's bytes, with its tick.
pub fn newest(bytes: &[u8]) -> Option<(u64, Checkpoint)> {
    bytes
        .chunks_exact(SLOT)
        .filter_map(|slot| {
            let (body, crc) = slot.split_at(SLOT - 4);
            (crc32fast::hash(body).to_le_bytes() == crc).then_some(())?;
            let tick = u64::from_le_bytes(body[..8].try_into().ok()?);
            Some((tick, Checkpoint::from_bytes(&body[8..])?))
        })
        .max_by_key(|(tick, _)| *tick)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Plant, PlantParams};
    use nalgebra::Point3;

    fn file_after(ticks: &[u64], c: &Checkpoint) -> Vec<u8> {
        let mut file = vec![0u8; 2 * SLOT];
        for &k in ticks {
            let (at, bytes) = encode(k, c);
            file[at as usize..at as usize + SLOT].copy_from_slice(&bytes);
        }
        file
    }

    #[test]
    fn the_newest_whole_slot_wins_and_a_torn_one_is_passed_over() {
        let params = PlantParams {
            max_speed: 4.0,
            max_climb: 2.0,
            max_accel: 3.0,
            velocity_tau: 0.4,
            yaw_tau: 0.3,
            gust_std: 0.1,
            gust_tau: 2.0,
            gps_noise: 0.1,
            wind: [0.0, 0.0],
        };
        let plant = Plant::new(params, Point3::new(1.0, 2.0, 3.0), 7);
        let c = plant.checkpoint();
        let mut file = file_after(&[4, 5], &c);
        assert_eq!(newest(&file).map(|(k, _)| k), Some(5));
        // Tick 6 torn half-way through its slot (slot 0): tick 5 (slot 1) is still there.
        let (at, bytes) = encode(6, &c);
        file[at as usize..at as usize + SLOT / 2].copy_from_slice(&bytes[..SLOT / 2]);
        assert_eq!(newest(&file).map(|(k, _)| k), Some(5));
        assert_eq!(newest(&[]), None);
    }
}
