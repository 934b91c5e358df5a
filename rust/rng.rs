//! The robust search's pseudo-random generator: SplitMix64 (Steele, Lea & Flood, *Fast splittable pseudorandom
//! number generators*, OOPSLA 2014) for uniform variates and the Box–Muller transform for standard normal pairs.
//! Small and fixed, so that a seed means the same sequence on every platform and in every release. The robust
//! search ([`crate::analysis::robust`]) draws its stream `(seed, stream)` from it; the loop's signals use the
//! counter form of the same SplitMix64 with a Box–Muller transform of lane operations ([`crate::sim::noise`]),
//! which gives the same bits on every vector width.

/// A SplitMix64 stream turned into standard normal variates.
#[derive(Clone, Debug)]
pub struct Gaussian {
    state: u64,
    spare: Option<f64>,
}

impl Gaussian {
    /// The stream `stream` of seed `seed`.
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut g = Gaussian {
            state: seed ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03),
            spare: None,
        };
        // Decorrelate nearby seeds.
        g.next_u64();
        g
    }

    fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform on (0, 1]: 53 random bits, never zero.
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 1.0) * (1.0 / (1u64 << 53) as f64)
    }

    /// The next standard normal variate.
    #[allow(clippy::should_implement_trait)]
    pub fn next(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let r = (-2.0 * self.uniform().ln()).sqrt();
        let theta = 2.0 * std::f64::consts::PI * self.uniform();
        self.spare = Some(r * theta.sin());
        r * theta.cos()
    }
}
