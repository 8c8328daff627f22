//! How to reproduce a live run bit for bit: the scenario it started from and every live
//! command it applied, each with the row (control tick) it took effect before. A live loop
//! keeps this instead of every record, so its memory stays bounded however long it runs,
//! while a recording started late, or an export, still gets every row from t = 0 by running
//! the log again ([`RunReplay`]; same scenario, seed and commands ⇒ the same records).
//!
//! Must not: read clocks or keep records (the replay produces them one by one).

use super::{LoopRecord, SimCommand, SimError, Simulation};
use crate::scenario::Scenario;

/// The reproducible description of a run (see the module doc).
#[derive(Debug, Clone)]
pub struct RunLog {
    /// The run's number in its loop.
    pub run_id: u64,
    /// The scenario the run started from.
    pub scenario: Scenario,
    /// Every applied live command, in order, with the row it preceded.
    pub commands: Vec<(u64, SimCommand)>,
    /// Rows (control ticks) the run has produced.
    pub rows: u64,
}

impl RunLog {
    /// A new run of `scenario`, with no rows yet.
    pub fn new(run_id: u64, scenario: Scenario) -> Self {
        Self {
            run_id,
            scenario,
            commands: Vec::new(),
            rows: 0,
        }
    }

    /// Note a command applied before row `self.rows` (only applied ones belong here).
    pub fn applied(&mut self, cmd: SimCommand) {
        self.commands.push((self.rows, cmd));
    }

    /// Run the log again: its `rows` records, in order (the simulation is built on the
    /// first record asked for, so this is cheap to make on a real-time thread).
    pub fn replay(&self) -> RunReplay {
        RunReplay {
            log: self.clone(),
            sim: None,
            next_cmd: 0,
            produced: 0,
        }
    }

    /// Every record of the run, produced again (tests and short runs; use
    /// [`RunLog::replay`] to stream a long one).
    pub fn records(&self) -> Result<Vec<LoopRecord>, SimError> {
        let mut r = self.replay();
        let mut out = Vec::with_capacity(self.rows as usize);
        while let Some(rec) = r.next_record()? {
            out.push(rec);
        }
        Ok(out)
    }
}

/// A run being produced again from its [`RunLog`].
pub struct RunReplay {
    log: RunLog,
    sim: Option<Simulation>,
    next_cmd: usize,
    produced: u64,
}

impl RunReplay {
    /// Rows this replay produces.
    pub fn rows(&self) -> u64 {
        self.log.rows
    }
    /// Rows produced so far.
    pub fn produced(&self) -> u64 {
        self.produced
    }

    /// The next record (`None` after the last row). Err: the scenario no longer builds, or a
    /// command the loop accepted is refused now (the log does not describe this code's run).
    pub fn next_record(&mut self) -> Result<Option<LoopRecord>, SimError> {
        if self.produced >= self.log.rows {
            return Ok(None);
        }
        let sim = match &mut self.sim {
            Some(s) => s,
            None => self.sim.insert(Simulation::new(&self.log.scenario)?),
        };
        while let Some((row, cmd)) = self.log.commands.get(self.next_cmd) {
            if *row > self.produced {
                break;
            }
            sim.apply(cmd.clone())?;
            self.next_cmd += 1;
        }
        self.produced += 1;
        Ok(Some(sim.step()))
    }
}
