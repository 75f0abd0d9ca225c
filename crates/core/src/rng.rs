//! Seeded randomness: xoshiro256++ seeded through SplitMix64.
//!
//! A named, fully specified generator written here so that a seed means the
//! same numbers on every platform, every compiler and every version of
//! formica's dependencies. Each consumer (a robot's sensor noise, the spawn
//! of a squad) derives its own stream with [`Rng::stream`], so the order in
//! which threads run never changes what a stream yields.

/// A xoshiro256++ generator.
#[derive(Clone, Debug)]
pub struct Rng {
    s: [u64; 4],
}

fn splitmix64(x: &mut u64) -> u64 {
    *x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *x;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Rng {
    pub fn new(seed: u64) -> Rng {
        let mut x = seed;
        Rng {
            s: [
                splitmix64(&mut x),
                splitmix64(&mut x),
                splitmix64(&mut x),
                splitmix64(&mut x),
            ],
        }
    }

    /// An independent stream for consumer `key` under `seed`.
    pub fn stream(seed: u64, key: u64) -> Rng {
        let mut x = seed ^ key.wrapping_mul(0xD1B5_4A32_D192_ED03);
        Rng::new(splitmix64(&mut x))
    }

    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1), 53 bits.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Standard normal, by the Box-Muller transform.
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.unit();
        let u2 = self.unit();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// Two independent standard normals from one Box-Muller draw (its
    /// cosine and its sine), with formica's own `sin_cos`: half the cost
    /// of two [`Rng::normal`]s, for the localization's noise.
    pub fn normal_pair(&mut self) -> (f64, f64) {
        let u1 = 1.0 - self.unit();
        let u2 = self.unit();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = crate::geometry::sin_cos(std::f64::consts::TAU * u2);
        (r * c, r * s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_of_normals_have_the_normals_moments() {
        let mut g = Rng::new(5);
        let n = 200_000;
        let (mut sa, mut sb, mut saa, mut sbb, mut sab) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for _ in 0..n {
            let (a, b) = g.normal_pair();
            (sa, sb, saa, sbb, sab) = (sa + a, sb + b, saa + a * a, sbb + b * b, sab + a * b);
        }
        let m = n as f64;
        for (mean, var) in [(sa / m, saa / m), (sb / m, sbb / m)] {
            assert!(
                mean.abs() < 0.01 && (var - 1.0).abs() < 0.01,
                "{mean} {var}"
            );
        }
        assert!((sab / m).abs() < 0.01, "correlated: {}", sab / m);
    }

    #[test]
    fn same_seed_same_numbers_and_streams_differ() {
        let a: Vec<u64> = (0..4).map(|_| Rng::new(1).next_u64()).collect();
        assert!(a.windows(2).all(|w| w[0] == w[1]));
        let mut s1 = Rng::stream(1, 0);
        let mut s2 = Rng::stream(1, 1);
        assert_ne!(s1.next_u64(), s2.next_u64());
    }

    #[test]
    fn known_first_output() {
        // Pins the generator: a change here changes every seeded scenario.
        let mut r = Rng::new(0);
        // Computed independently from the published algorithms.
        assert_eq!(r.next_u64(), 0x5317_5D61_490B_23DF);
        let u: f64 = (0..10_000).map(|_| r.unit()).sum::<f64>() / 10_000.0;
        assert!((u - 0.5).abs() < 0.02);
    }
}
