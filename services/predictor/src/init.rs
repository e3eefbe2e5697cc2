//! Nguyen-Widrow initialisation (MATLAB `initnw`), for inputs scaled into [-1, 1]: each
//! layer's weight rows get random directions and norm β = 0.7·H^(1/I), biases are spread
//! uniformly over [-β, β], so the units' active regions tile the input range.

use crate::net::{Net, HID1, HIDDEN, IN1, INPUTS, OUTPUTS};
use rand::Rng;

fn layer(w: &mut [f64], units: usize, inputs: usize, rng: &mut impl Rng) {
    let beta = 0.7 * (units as f64).powf(1.0 / inputs as f64);
    for u in 0..units {
        let row = &mut w[u * (inputs + 1)..(u + 1) * (inputs + 1)];
        for v in row[..inputs].iter_mut() {
            *v = rng.random_range(-1.0..1.0);
        }
        let norm = row[..inputs]
            .iter()
            .map(|v| v * v)
            .sum::<f64>()
            .sqrt()
            .max(1e-12);
        for v in row[..inputs].iter_mut() {
            *v *= beta / norm;
        }
        row[inputs] = rng.random_range(-beta..beta);
    }
}

/// A freshly initialised network.
pub fn nguyen_widrow(rng: &mut impl Rng) -> Net {
    let mut net = Net::zeros();
    let (hidden, output) = net.w.split_at_mut(HIDDEN * IN1);
    layer(hidden, HIDDEN, INPUTS, rng);
    layer(output, OUTPUTS, HIDDEN, rng);
    debug_assert_eq!(output.len(), OUTPUTS * HID1);
    net
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn rows_have_the_nguyen_widrow_norm() {
        let net = nguyen_widrow(&mut rand_chacha::ChaCha8Rng::seed_from_u64(1));
        let beta = 0.7 * (HIDDEN as f64).powf(1.0 / INPUTS as f64);
        for j in 0..HIDDEN {
            let row = &net.w[j * IN1..j * IN1 + INPUTS];
            let norm = row.iter().map(|v| v * v).sum::<f64>().sqrt();
            assert!((norm - beta).abs() < 1e-9);
            assert!(net.w[j * IN1 + INPUTS].abs() <= beta);
        }
    }
}
