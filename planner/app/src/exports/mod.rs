//! Exports of a training cycle or a stored plan for other systems: the cycle as an OpenSim
//! motion file ([`mot`], `simulate --mot`) and a plan as a FHIR R4B Bundle ([`fhir`]). Both are
//! plain functions from data to text or to a `Serialize` document; the caller writes the file
//! (the CLI through its output layer, the clinic server into its response).

pub mod mot;

pub mod fhir;
