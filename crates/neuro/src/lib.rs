//! neuro
