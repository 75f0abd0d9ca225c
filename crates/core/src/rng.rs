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

    /// Two independent standard normals, each by the ziggurat
    /// ([`Rng::gaussian`]): for the localization's noise, drawn a robot
    /// and step.
    pub fn normal_pair(&mut self) -> (f64, f64) {
        let z = &*ZIGGURAT;
        (self.ziggurat(z), self.ziggurat(z))
    }

    /// A standard normal by Marsaglia and Tsang's ziggurat ("The ziggurat
    /// method for generating random variables", J. Stat. Software 5(8),
    /// 2000), 128 layers: one 64-bit draw, a table look-up and a product
    /// almost always (98.8 % of draws); a rejection test against the
    /// density in a layer's edge, or a draw from the tail beyond
    /// `R` (Marsaglia 1964), otherwise. Cheaper than [`Rng::normal`]'s
    /// Box-Muller (a logarithm, a root, a sine and cosine), which stays
    /// for the consumers whose numbers a seed already pins.
    pub fn gaussian(&mut self) -> f64 {
        self.ziggurat(&ZIGGURAT)
    }

    /// [`Rng::gaussian`] from the tables `z`.
    #[inline]
    fn ziggurat(&mut self, z: &Ziggurat) -> f64 {
        loop {
            let bits = self.next_u64();
            let i = (bits & (ZIGGURAT_LAYERS as u64 - 1)) as usize;
            let sign = if bits & ZIGGURAT_LAYERS as u64 == 0 {
                1.0
            } else {
                -1.0
            };
            let x = ((bits >> 11) as f64 * (1.0 / (1u64 << 53) as f64)) * z.x[i];
            if x < z.x[i + 1] {
                return sign * x;
            }
            if i == 0 {
                return sign * self.gaussian_tail();
            }
            let y = z.f[i] + (z.f[i + 1] - z.f[i]) * self.unit();
            if y < (-0.5 * x * x).exp() {
                return sign * x;
            }
        }
    }

    /// A standard normal conditioned to exceed the ziggurat's base `R`.
    fn gaussian_tail(&mut self) -> f64 {
        loop {
            let a = -(1.0 - self.unit()).ln() / ZIGGURAT_R;
            let b = -(1.0 - self.unit()).ln();
            if 2.0 * b >= a * a {
                return ZIGGURAT_R + a;
            }
        }
    }
}

/// The ziggurat's layers, its base's right edge and each layer's area
/// under `exp(−x²/2)` (Marsaglia and Tsang's constants for 128 layers).
const ZIGGURAT_LAYERS: usize = 128;
const ZIGGURAT_R: f64 = 3.442619855899;
const ZIGGURAT_V: f64 = 9.91256303526217e-3;

/// The ziggurat's tables: `x[i]` the right edge of layer `i` (`x[0]` the
/// base's width were it a rectangle of area `V`, `x[1] = R`, down to
/// `x[128] = 0`), `f[i] = exp(−x[i]²/2)`. Layer `i ≥ 1` is the rectangle
/// `[0, x[i]] × [f[i], f[i+1]]`, all of area `V`.
struct Ziggurat {
    x: [f64; ZIGGURAT_LAYERS + 1],
    f: [f64; ZIGGURAT_LAYERS + 1],
}

static ZIGGURAT: std::sync::LazyLock<Ziggurat> = std::sync::LazyLock::new(Ziggurat::new);

impl Ziggurat {
    fn new() -> Ziggurat {
        let density = |x: f64| (-0.5 * x * x).exp();
        let mut x = [0.0; ZIGGURAT_LAYERS + 1];
        x[0] = ZIGGURAT_V / density(ZIGGURAT_R);
        x[1] = ZIGGURAT_R;
        for i in 1..ZIGGURAT_LAYERS - 1 {
            x[i + 1] = (-2.0 * (ZIGGURAT_V / x[i] + density(x[i])).ln()).sqrt();
        }
        let f = x.map(density);
        Ziggurat { x, f }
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
    fn the_ziggurats_layers_close_at_the_top_and_its_draws_are_normal() {
        let z = Ziggurat::new();
        // The top layer, built from the one below, reaches the density's
        // peak: Marsaglia and Tsang's R and V are consistent.
        let top = ZIGGURAT_LAYERS - 1;
        let reach = z.f[top] + ZIGGURAT_V / z.x[top];
        assert!((reach - 1.0).abs() < 1e-9, "{reach}");
        assert!(z.x.windows(2).all(|w| w[0] > w[1]), "edges decrease");
        // A histogram of draws against the normal's probabilities, bins
        // of 0.25 out to ±4.5 and the tails beyond: chi-square with 37
        // degrees of freedom, 1e6 draws (its 99.9 % point is 69.3).
        let mut g = Rng::new(11);
        let n = 1_000_000;
        let edges: Vec<f64> = (0..=36).map(|k| -4.5 + 0.25 * k as f64).collect();
        let mut counts = vec![0u64; edges.len() + 1];
        for _ in 0..n {
            let v = g.gaussian();
            counts[edges.partition_point(|&e| e <= v)] += 1;
        }
        let cdf = |x: f64| 0.5 * (1.0 + erf(x / std::f64::consts::SQRT_2));
        let mut chi2 = 0.0;
        for (k, &c) in counts.iter().enumerate() {
            let lo = if k == 0 { 0.0 } else { cdf(edges[k - 1]) };
            let hi = if k == edges.len() { 1.0 } else { cdf(edges[k]) };
            let expected = n as f64 * (hi - lo);
            chi2 += (c as f64 - expected).powi(2) / expected;
        }
        assert!(chi2 < 69.3, "chi-square {chi2}: {counts:?}");
        // The tail beyond R is drawn (about 1 in 1,700 draws).
        let beyond = (0..200_000)
            .filter(|_| g.gaussian().abs() > ZIGGURAT_R)
            .count();
        assert!((60..180).contains(&beyond), "{beyond} beyond R");
    }

    /// The error function (Abramowitz and Stegun 7.1.26 is too coarse for
    /// a million draws; this is its series and continued fraction).
    fn erf(x: f64) -> f64 {
        if x < 0.0 {
            return -erf(-x);
        }
        if x < 3.0 {
            // Maclaurin series: 2/√π Σ (−1)ⁿ x^(2n+1) / (n! (2n+1)).
            let (mut term, mut sum) = (x, x);
            for n in 1..200 {
                term *= -x * x / n as f64;
                sum += term / (2 * n + 1) as f64;
            }
            return sum * 2.0 / std::f64::consts::PI.sqrt();
        }
        // erfc's continued fraction (Lentz would do; 60 terms is plenty here).
        let mut f = 0.0;
        for k in (1..60).rev() {
            f = (k as f64 * 0.5) / (x + f);
        }
        1.0 - (-x * x).exp() / (std::f64::consts::PI.sqrt() * (x + f))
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
