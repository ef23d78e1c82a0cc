//! Planar Denavit–Hartenberg forward kinematics of the open leg chain hip → knee → ankle → pedal.
//!
//! Standard (distal) D-H: frame i sits at the far end of link i and
//! ⁰Tᵢ = Π_{j≤i} Rz(θⱼ)·Tz(dⱼ)·Tx(aⱼ)·Rx(αⱼ). In the sagittal plane every αⱼ = 0 and dⱼ = 0
//! (article Table II), so the chain is planar; θ₁ is the thigh angle from +x and θ₂, θ₃ are the
//! relative angles at the knee and the ankle (shank from thigh, foot from shank).

use nalgebra::{Matrix4, Vector2};

/// One standard D-H transform: link length `a` [m], twist `alpha` [rad], offset `d` [m],
/// joint angle `theta` [rad].
pub fn dh_transform(a: f64, alpha: f64, d: f64, theta: f64) -> Matrix4<f64> {
    let (st, ct) = theta.sin_cos();
    let (sa, ca) = alpha.sin_cos();
    Matrix4::new(
        ct,
        -st * ca,
        st * sa,
        a * ct,
        st,
        ct * ca,
        -ct * sa,
        a * st,
        0.0,
        sa,
        ca,
        d,
        0.0,
        0.0,
        0.0,
        1.0,
    )
}

/// Poses ⁰T₁, ⁰T₂, ⁰T₃ of the frames at the knee, the ankle and the pedal joint.
///
/// `lengths`: thigh, shank, foot [m]; `theta`: thigh angle from +x, knee and ankle relative
/// angles [rad].
pub fn forward_poses(lengths: [f64; 3], theta: [f64; 3]) -> [Matrix4<f64>; 3] {
    let mut pose = Matrix4::identity();
    let mut out = [Matrix4::identity(); 3];
    for i in 0..3 {
        pose *= dh_transform(lengths[i], 0.0, 0.0, theta[i]);
        out[i] = pose;
    }
    out
}

/// Knee, ankle and pedal-joint positions in the hip frame [m] (see [`forward_poses`]).
pub fn forward_points(lengths: [f64; 3], theta: [f64; 3]) -> [Vector2<f64>; 3] {
    forward_poses(lengths, theta).map(|t| Vector2::new(t[(0, 3)], t[(1, 3)]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dh_chain_equals_plain_trigonometry() {
        let l = [0.48, 0.393, 0.131];
        for &(t1, t2, t3) in &[(0.1, -1.7, 1.2), (-0.4, -2.2, 2.9), (1.0, 0.5, -0.3)] {
            let pts = forward_points(l, [t1, t2, t3]);
            let k = Vector2::new(l[0] * t1.cos(), l[0] * t1.sin());
            let a = k + Vector2::new(l[1] * (t1 + t2).cos(), l[1] * (t1 + t2).sin());
            let p = a + Vector2::new(l[2] * (t1 + t2 + t3).cos(), l[2] * (t1 + t2 + t3).sin());
            for (got, want) in pts.iter().zip([k, a, p]) {
                assert!((got - want).norm() < 1e-15, "{got} vs {want}");
            }
            let poses = forward_poses(l, [t1, t2, t3]);
            // the end frame's x axis is the foot direction
            assert!((poses[2][(0, 0)] - (t1 + t2 + t3).cos()).abs() < 1e-15);
            assert!((poses[2][(1, 0)] - (t1 + t2 + t3).sin()).abs() < 1e-15);
        }
    }
}
