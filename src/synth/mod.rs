//! The synthetic interaction dataset: posed bodies with scenes built around them, and the
//! dataset format the trainer reads.
