//! The workspace: the points the ankle and the pedal joint can reach for given joint ranges.
//!
//! The article (Fig. 12) reports, for subject 4's measured ranges, a ring of inner radius
//! ≈130 mm and outer radius ≈612 mm; it does not say about which centre. We report the ring
//! about the hip, where the ankle radius follows in closed form from the knee angle alone:
//! |A|² = a₁² + a₂² − 2a₁a₂·cos(knee).

use nalgebra::Vector2;

use crate::kinematics::unit;

/// Ranges of the clinical joint angles (min, max) [rad].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointRanges {
    /// Hip (90° = horizontal thigh).
    pub hip: (f64, f64),
    /// Knee interior angle (180° = straight).
    pub knee: (f64, f64),
    /// Ankle interior angle between shank and foot link.
    pub ankle: (f64, f64),
}

/// Reachable points and their radii about the hip.
#[derive(Debug, Clone, PartialEq)]
pub struct Workspace {
    /// Ankle positions on the grid of joint angles [m].
    pub ankle_points: Vec<Vector2<f64>>,
    /// Pedal-joint positions on the grid of joint angles [m].
    pub pedal_points: Vec<Vector2<f64>>,
    /// Smallest and largest ankle distance from the hip [m] (exact, from the knee range).
    pub ankle_radius_m: (f64, f64),
    /// Smallest and largest pedal-joint distance from the hip over the grid [m].
    pub pedal_radius_m: (f64, f64),
}

/// Sweeps `grid` values of each joint over its range (grid ≥ 2). The knee flexes with the shank
/// clockwise of the thigh and the foot link turns counter-clockwise of the shank, as on the
/// device's knee-up closure.
pub fn workspace(lengths: [f64; 3], ranges: &JointRanges, grid: usize) -> Workspace {
    let [a1, a2, a3] = lengths;
    let grid = grid.max(2);
    let steps = |(lo, hi): (f64, f64)| {
        (0..grid).map(move |i| lo + (hi - lo) * i as f64 / (grid - 1) as f64)
    };
    let mut ankle_points = Vec::with_capacity(grid * grid);
    let mut pedal_points = Vec::with_capacity(grid * grid * grid);
    for hip in steps(ranges.hip) {
        let thigh = hip - std::f64::consts::FRAC_PI_2;
        for knee in steps(ranges.knee) {
            let shank = thigh - (std::f64::consts::PI - knee);
            let ankle = a1 * unit(thigh) + a2 * unit(shank);
            ankle_points.push(ankle);
            for ank in steps(ranges.ankle) {
                let foot = shank + (std::f64::consts::PI - ank);
                pedal_points.push(ankle + a3 * unit(foot));
            }
        }
    }
    let radius = |k: f64| (a1 * a1 + a2 * a2 - 2.0 * a1 * a2 * k.cos()).sqrt();
    let (k0, k1) = ranges.knee;
    let r = (radius(k0), radius(k1));
    let pedal_radius_m = pedal_points
        .iter()
        .map(|p| p.norm())
        .fold((f64::INFINITY, 0.0_f64), |(lo, hi), r| {
            (lo.min(r), hi.max(r))
        });
    Workspace {
        ankle_points,
        pedal_points,
        ankle_radius_m: (r.0.min(r.1), r.0.max(r.1)),
        pedal_radius_m,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cycle::{simulate, CycleParams};
    use crate::kinematics::{Linkage, ANKLE, HIP, KNEE};
    use crate::{Device, Subject};

    #[test]
    fn simulated_cycle_lies_inside_the_workspace_of_its_ranges() {
        let s = Subject::reference();
        let link = Linkage::new(&s, &Device::reference());
        let samples = simulate(&link, &CycleParams::default().build().unwrap()).unwrap();
        let r = crate::cycle::sampled_ranges(&samples);
        let ranges = JointRanges {
            hip: (r.min[HIP], r.max[HIP]),
            knee: (r.min[KNEE], r.max[KNEE]),
            ankle: (r.min[ANKLE], r.max[ANKLE]),
        };
        let w = workspace([s.thigh_m, s.shank_m, s.foot_m], &ranges, 9);
        for smp in &samples {
            let ra = smp.pose.ankle.norm();
            assert!(ra >= w.ankle_radius_m.0 - 1e-12 && ra <= w.ankle_radius_m.1 + 1e-12);
        }
        // the grid reproduces the exact ankle radii at its corners
        let grid_max = w.ankle_points.iter().map(|p| p.norm()).fold(0.0, f64::max);
        assert!((grid_max - w.ankle_radius_m.1).abs() < 1e-12);
        // and the convention matches the device's closure: each pose's pedal is a grid-like point
        let p = samples[0].pose;
        let knee = samples[0].joints.angle[KNEE];
        let ank = samples[0].joints.angle[ANKLE];
        let thigh = samples[0].joints.angle[HIP] - std::f64::consts::FRAC_PI_2;
        let shank = thigh - (std::f64::consts::PI - knee);
        let foot = shank + (std::f64::consts::PI - ank);
        let pedal = s.thigh_m * unit(thigh) + s.shank_m * unit(shank) + s.foot_m * unit(foot);
        assert!((pedal - p.pedal).norm() < 1e-9);
    }
}
