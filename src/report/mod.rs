//! Post-processing: plots, crack maps, VTK, campaigns.
