//! muscle
