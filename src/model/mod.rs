//! The POSA cVAE in burn: spiral convolutions on the body hierarchy, training and sampling.
