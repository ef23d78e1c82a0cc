//! Exports of a training cycle or a stored plan for other systems: the cycle as an OpenSim
//! motion file ([`mot`], `simulate --mot`). A plain function from data to text; the caller
//! writes the file (the CLI through its output layer, the clinic server into its response).

pub mod mot;
