//! Random numbers: PCG32 (O'Neill 2014) and a 64-bit mixing hash for deriving streams.

/// The PCG32 generator (XSH-RR output, 64-bit LCG state) with a selectable stream.
#[derive(Clone, Debug)]
pub struct Pcg32 {
    state: u64,
    inc: u64,
}

const MULT: u64 = 6364136223846793005;

impl Pcg32 {
    /// A generator for `seed` on stream `stream` (distinct streams are independent sequences).
    #[must_use]
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut r = Self { state: 0, inc: (stream << 1) | 1 };
        r.next_u32();
        r.state = r.state.wrapping_add(seed);
        r.next_u32();
        r
    }

    /// The next 32 random bits.
    #[inline]
    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old.wrapping_mul(MULT).wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        let rot = (old >> 59) as u32;
        xorshifted.rotate_right(rot)
    }

    /// A uniform float in `[0, 1)` (24 random mantissa bits, so never 1).
    #[inline]
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
    }
}

/// A 64-bit mixing function (the SplitMix64 finaliser): turns structured keys such as
/// (seed, pixel, sample) into well-spread stream seeds.
#[inline]
#[must_use]
pub fn hash_u64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_reference_pcg32_sequence() {
        // pcg32-demo from the PCG reference implementation: seed 42, stream 54.
        let mut r = Pcg32::new(42, 54);
        let want = [0xa15c02b7u32, 0x7b47f409, 0xba1d3330, 0x83d2f293, 0xbfa4784b, 0xcbed606e];
        for w in want {
            assert_eq!(r.next_u32(), w);
        }
    }

    #[test]
    fn floats_are_in_unit_interval_with_mean_half() {
        let mut r = Pcg32::new(1, 2);
        let n = 100_000;
        let mut sum = 0.0f64;
        for _ in 0..n {
            let x = r.next_f32();
            assert!((0.0..1.0).contains(&x));
            sum += f64::from(x);
        }
        let mean = sum / f64::from(n);
        // standard error is 1/sqrt(12 n) ≈ 0.0009; allow 5 of them
        assert!((mean - 0.5).abs() < 0.0046, "mean {mean}");
    }
}
