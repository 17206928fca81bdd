//! `report`: the study's tables and figures (§3.9 validation, §4 Table III, Figs. 4–5) from plain
//! gait traces. Knows nothing about physics: a simulator fills a [`GaitTrace`] (or saves it as
//! JSON) and [`write_report`] writes Markdown/CSV tables and SVG figures.
//!
//! Pipeline: trace → strides (heel strike to heel strike, 0..100 %) → stride means and
//! spatiotemporal values → Table III, Fig. 4, Fig. 5 against the normative data embedded from
//! `models/normative/`.

/// The study over several seeds: Table III's median and range, gains, claims, a dot plot.
pub mod aggregate;
pub mod battery;
/// The CPG figure (issue 18): every neuron over two strides, gait beside free run.
pub mod cpg_figure;
/// The CPG diagnostics table (issue 18): `cpg_<ctrl>-<stage>.md`.
pub mod cpg_table;
mod csv;
/// The crate's error type.
pub mod error;
/// Fig. 4 (angles, moments, GRF vs % cycle) and Fig. 5 (excitation sources per muscle) as SVG.
pub mod figures;
/// `report.html`: one self-contained page of the table, figures, animations and provenance.
pub mod html;
/// Falisse 2019 curves, Perry 1992 EMG on/off, Finley & Cody 1970 ranges: loaders.
pub mod normative;
/// The reproduced study as data: its stages, published Table III and claims.
pub mod paper;
/// Velocity, step frequency, step length, walk ratio.
pub mod spatiotemporal;
/// Event detection, stride splitting, time normalization, stride means.
pub mod stride;
/// Table III writer with the study's published values as reference.
pub mod table3;
/// Trace data types (serde).
pub mod trace;
/// `write_report`: everything into one folder.
pub mod writer;

pub use aggregate::Survival;
pub use cpg_figure::{two_strides, write_cpg_figure, CpgFigure};
pub use cpg_table::{cpg_markdown, write_cpg_table, CpgTable};
pub use error::{ReportError, Result};
pub use figures::{write_fig4, write_fig5, Analysed, FIG4_PANELS, FIG5_MUSCLES};
pub use html::{HtmlReport, Media, ProvenanceRow, TableLink};
pub use normative::{EmgBurst, NormCurve, NormalRange, Normative};
pub use paper::{ClaimSpec, Comparison, Paper, Quantity, ReportStage, StudyValues, Term};
pub use spatiotemporal::{spatiotemporal, Spatiotemporal};
pub use stride::{
    analyze_strides, detect_events, interpolate, normalize_stride, EventOptions, MeanCurve,
    StrideAnalysis, StrideOptions, CPG_WINDOW_AFTER_SWITCH_S,
};
pub use table3::{table3_csv, table3_html, table3_markdown, Table3Row};
pub use trace::{GaitEvent, GaitSummary, GaitTrace, MuscleTrace, Series, LEFT, RIGHT};
pub use writer::{table3_rows, write_report, write_report_with, ReportFiles, ReportOptions};
