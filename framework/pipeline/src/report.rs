//! What a stage tells its caller while it runs: progress of its long loops, notes and warnings,
//! and each finished stage's report (so that `skil run` prints every stage as it ends).

use crate::{CollectReport, EvalReport, ReferenceReport, TrainReport};

/// The long loops that report progress.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stage {
    /// Expert episodes written (`done` of `total` episodes).
    Collect,
    /// Dataset frames described (`done` of `total` frames).
    Describe,
    /// Optimiser steps (`done` of `total` steps; `total` is known after the first step).
    Train,
    /// Evaluation episodes run.
    Eval,
    /// Dataset frames tracked (`done` of `total` frames).
    Track,
}

/// One progress update of a [`Stage`].
#[derive(Debug, Clone, PartialEq)]
pub struct ProgressEvent<'a> {
    /// Which loop.
    pub stage: Stage,
    /// Units done.
    pub done: u64,
    /// Units in all (0 while unknown).
    pub total: u64,
    /// A short status, e.g. `loss 0.1234 lr 1.00e-4`, `(3 tried)` (may be empty).
    pub message: &'a str,
}

/// A finished stage's report, as [`Reporter::stage_done`] receives it.
#[derive(Debug, Clone, Copy)]
pub enum StageReport<'a> {
    /// Demonstrations written.
    Collect(&'a CollectReport),
    /// Reference built.
    Reference(&'a ReferenceReport),
    /// Policy trained.
    Train(&'a TrainReport),
    /// Policy evaluated (report files written).
    Eval(&'a EvalReport),
}

/// Receives what stages report while they run. Every method has a default: progress, notes and
/// finished stages are dropped, warnings go to stderr. `Send`, so that a pipeline can move to
/// the worker that serves a policy (`skil serve`).
pub trait Reporter: Send {
    /// A loop made progress.
    fn progress(&self, _event: &ProgressEvent<'_>) {}
    /// A loop ended (its progress display can go).
    fn progress_done(&self, _stage: Stage) {}
    /// Something the user should read on the way (e.g. weights being fetched).
    fn note(&self, _text: &str) {}
    /// Something that may be wrong but does not stop the stage (a changed spec allowed, …).
    fn warn(&self, text: &str) {
        eprintln!("{text}");
    }
    /// A stage ended with this report.
    fn stage_done(&self, _report: StageReport<'_>) {}
}

/// A [`Reporter`] that keeps quiet (warnings still go to stderr).
#[derive(Debug, Clone, Copy, Default)]
pub struct NoReport;

impl Reporter for NoReport {}
