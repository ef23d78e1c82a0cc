//! What each plan setting a user gives may be (the model's table, `rehabplan_model::input_range`,
//! has the patient, the device and the cycle): one range per quantity for every command, the
//! patients file and the server.

use rehabplan_model::input_range::InputRange;
use rehabplan_model::smoothness::CLINICAL_N_CAP_DEG;

/// The smallest hip swing amplitude a plan may choose.
pub const N_MIN_DEG: InputRange = InputRange::closed("n_min", 0.5, CLINICAL_N_CAP_DEG, "deg");
/// The largest hip swing amplitude a plan may choose: never above the clinical cap.
pub const N_MAX_DEG: InputRange = InputRange::closed("n_max", 0.5, CLINICAL_N_CAP_DEG, "deg");
/// A target knee range of motion.
pub const TARGET_KNEE_ROM_DEG: InputRange =
    InputRange::closed("target_knee_rom_deg", 1.0, 135.0, "deg");
/// A target hip range of motion: at most the swing at the cap.
pub const TARGET_HIP_ROM_DEG: InputRange =
    InputRange::closed("target_hip_rom_deg", 1.0, 2.0 * CLINICAL_N_CAP_DEG, "deg");
/// The smallest knee angle over the cycle.
pub const KNEE_MIN_DEG: InputRange = InputRange::closed("knee_min_deg", 0.0, 179.0, "deg");
/// The largest knee angle over the cycle.
pub const KNEE_MAX_DEG: InputRange = InputRange::closed("knee_max_deg", 1.0, 180.0, "deg");
/// The largest ankle excursion over the cycle.
pub const ANKLE_ROM_MAX_DEG: InputRange =
    InputRange::closed("ankle_rom_max_deg", 1.0, 180.0, "deg");
/// How far from failing to close the loop must stay.
pub const CLOSURE_MARGIN_MM: InputRange = InputRange::closed("closure_margin_mm", 0.0, 100.0, "mm");
/// The resolution of the seat's distance scale.
pub const DISTANCE_STEP_MM: InputRange = InputRange::closed("distance_step_mm", 0.1, 50.0, "mm");
/// The resolution of the hip amplitude's setting.
pub const N_STEP_DEG: InputRange = InputRange::closed("n_step_deg", 0.01, 1.0, "deg");

/// Every range of this table.
pub const ALL: [InputRange; 10] = [
    N_MIN_DEG,
    N_MAX_DEG,
    TARGET_KNEE_ROM_DEG,
    TARGET_HIP_ROM_DEG,
    KNEE_MIN_DEG,
    KNEE_MAX_DEG,
    ANKLE_ROM_MAX_DEG,
    CLOSURE_MARGIN_MM,
    DISTANCE_STEP_MM,
    N_STEP_DEG,
];
