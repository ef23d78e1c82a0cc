//! A fixed random cohort of patients to time the planner over: stature uniform in 150–195 cm,
//! weight from a body-mass index uniform in 18–35 kg/m², the three foci in turn. Seeded, so
//! every run and every machine plans the same patients.

use rehabplan_planner::{Focus, PlanParams, PlanRequest};

/// Patients in the cohort the issue asks for.
pub const COHORT_SIZE: usize = 1000;

/// Seed of the cohort (any fixed value; changing it changes the cohort and its numbers).
pub const SEED: u64 = 0x5EED_0013;

/// One patient of the cohort.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Patient {
    /// Position in the cohort.
    pub id: usize,
    /// Stature [cm].
    pub height_cm: f64,
    /// Body weight [kg].
    pub weight_kg: f64,
    /// Training focus.
    pub focus: Focus,
}

impl Patient {
    /// The default plan request for this patient (segment lengths scaled from stature).
    pub fn request(&self) -> PlanRequest {
        let mut p = PlanParams::default();
        p.subject.height_cm = self.height_cm;
        p.subject.weight_kg = self.weight_kg;
        p.focus = self.focus;
        p.build().expect("cohort patients are valid requests")
    }
}

/// SplitMix64 (Steele, Lea & Flood 2014): small, fast and good enough to spread a cohort.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [lo, hi).
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        // the top 53 bits give every double in [0, 1) on a 2⁻⁵³ grid
        let u = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    }
}

/// The first `n` patients of the seeded cohort (a prefix of a longer one).
pub fn cohort(n: usize) -> Vec<Patient> {
    let mut rng = SplitMix64(SEED);
    let foci = [Focus::Hip, Focus::Knee, Focus::Balanced];
    (0..n)
        .map(|id| {
            let height_cm = rng.uniform(150.0, 195.0);
            let bmi = rng.uniform(18.0, 35.0);
            let h_m = height_cm / 100.0;
            Patient {
                id,
                height_cm,
                weight_kg: bmi * h_m * h_m,
                focus: foci[id % foci.len()],
            }
        })
        .collect()
}
