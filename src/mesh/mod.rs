//! The body mesh hierarchy for the model: levels made by quadric edge collapse (down-sampling is
//! a vertex selection, up-sampling barycentric) and the spiral neighbourhoods of each level.
