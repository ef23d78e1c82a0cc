//! Mass properties of the four moving bodies. Every number and its source is here.
//!
//! - Segment masses: article Table I (P95 adult male) thigh 10.59 kg, shank 3.38 kg, foot
//!   0.977 kg at a body weight of 75 kg (GB 10000-1988 P95); scaled by weight / 75 kg for other
//!   subjects (DESIGN.md §4.6; they match de Leva's male fractions to within 5 %).
//! - Centres of mass: article Table I, 240 / 146.5 / 65.5 mm from the proximal joint on the
//!   480 / 393 / 131 mm segments; kept as fractions of the segment length when lengths change.
//! - Inertias about the COM: radii of gyration from de Leva (1996, J. Biomech. 29(9):1223–1230,
//!   male, sagittal axis) as fractions of segment length: thigh 0.329, shank 0.251, foot 0.257
//!   (the article gives none).
//! - Crank: the article's prototype shaft, aluminium alloy 2.74 g/cm³ (article Table III),
//!   length 131 mm. The cross-section is not given: we assume a solid rectangular bar 30 mm wide
//!   (in the plane of rotation) and 10 mm thick, COM at mid-length, I = m(L² + w²)/12.

use crate::device::Device;
use crate::subject::{Subject, TABLE_I_WEIGHT_KG};

/// Table I segment masses thigh, shank, foot at 75 kg body weight [kg].
pub const TABLE_I_MASS_KG: [f64; 3] = [10.59, 3.38, 0.977];
/// Table I COM positions as fractions of segment length from the proximal joint.
pub const TABLE_I_COM_FRACTION: [f64; 3] = [240.0 / 480.0, 146.5 / 393.0, 65.5 / 131.0];
/// de Leva (1996) male sagittal radii of gyration about the COM, fractions of segment length.
pub const DE_LEVA_GYRATION: [f64; 3] = [0.329, 0.251, 0.257];
/// Density of the crank's aluminium alloy [kg/m³] (article Table III: 2.74 g/cm³).
pub const CRANK_DENSITY_KG_M3: f64 = 2740.0;
/// Assumed crank cross-section: width in the plane of rotation × thickness [m].
pub const CRANK_SECTION_M: (f64, f64) = (0.030, 0.010);
/// Gravitational acceleration [m/s²].
pub const GRAVITY_M_S2: f64 = 9.81;

/// Mass properties of one rigid body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    /// Mass [kg].
    pub mass_kg: f64,
    /// Distance of the COM from the proximal joint along the segment [m].
    pub com_m: f64,
    /// Moment of inertia about the COM, out of the plane [kg·m²].
    pub inertia_kgm2: f64,
}

/// The four moving bodies in the order thigh, shank, foot, crank (the segment indices).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bodies(pub [Body; 4]);

impl Bodies {
    /// Mass properties of `subject`'s leg and `device`'s crank.
    pub fn new(subject: &Subject, device: &Device) -> Bodies {
        let lengths = [subject.thigh_m, subject.shank_m, subject.foot_m];
        let scale = subject.weight_kg / TABLE_I_WEIGHT_KG;
        let leg = |i: usize| {
            let m = TABLE_I_MASS_KG[i] * scale;
            let k = DE_LEVA_GYRATION[i] * lengths[i];
            Body {
                mass_kg: m,
                com_m: TABLE_I_COM_FRACTION[i] * lengths[i],
                inertia_kgm2: m * k * k,
            }
        };
        let (w, t) = CRANK_SECTION_M;
        let l = device.crank_m;
        let m = CRANK_DENSITY_KG_M3 * l * w * t;
        let crank = Body {
            mass_kg: m,
            com_m: l / 2.0,
            inertia_kgm2: m * (l * l + w * w) / 12.0,
        };
        Bodies([leg(0), leg(1), leg(2), crank])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_bodies_are_table_i() {
        let b = Bodies::new(&Subject::reference(), &Device::reference()).0;
        assert!((b[0].mass_kg - 10.59).abs() < 1e-12);
        assert!((b[1].com_m - 0.1465).abs() < 1e-12);
        assert!((b[2].com_m - 0.0655).abs() < 1e-12);
        assert!((b[0].inertia_kgm2 - 10.59 * (0.329 * 0.48f64).powi(2)).abs() < 1e-12);
        // 2740 kg/m³ × 0.131 m × 30 mm × 10 mm
        assert!((b[3].mass_kg - 0.107682).abs() < 1e-6);
    }
}
