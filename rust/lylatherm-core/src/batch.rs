//! Many steppable runs advanced together: the engine of the batched environments.
//!
//! A [`SimulationBatch`] owns `len` slots, each empty or holding a [`Simulation`]. One call to
//! [`SimulationBatch::advance`] moves every selected slot by the same number of inner steps,
//! each with its own [`Action`], across the batch's worker threads. The slots never share
//! state, so a slot's bits do not depend on the thread count or on its neighbours: slot `i`
//! equals a lone `Simulation` built and driven the same way. The slots may hold runs of
//! different configurations (instances: other plant parameters, scenario settings, laws);
//! [`SimulationBatch::advance_shielded_each`] then shields each with its own certifier.

use crate::certificate::Certifier;
use crate::error::{EngineError, Result};
use crate::law::Action;
use crate::report::Interval;
use crate::shield::{IntervalReport, Shield};
use crate::simulation::Simulation;
use rayon::prelude::*;
use std::borrow::Borrow;
use std::sync::atomic::AtomicBool;

/// Below this many selected slots the batch is stepped on the calling thread: one slot has
/// nothing to share out, and thread dispatch would only add latency.
const PARALLEL_MINIMUM: usize = 2;

/// Runs stepped together; see the module documentation.
pub struct SimulationBatch {
    slots: Vec<Option<Simulation>>,
    pool: Option<rayon::ThreadPool>,
    threads: usize,
}

impl std::fmt::Debug for SimulationBatch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimulationBatch").field("len", &self.slots.len()).field("threads", &self.threads).finish()
    }
}

impl SimulationBatch {
    /// `len` empty slots stepped on `threads` worker threads (`0`: one per core, `1`: the
    /// calling thread only).
    pub fn new(len: usize, threads: usize) -> Result<Self> {
        if len == 0 {
            return Err(EngineError::CountOutOfRange { field: "num_envs", value: 0, allowed: "[1, inf)".into() });
        }
        let threads = if threads == 0 { std::thread::available_parallelism().map_or(1, |n| n.get()) } else { threads };
        let threads = threads.min(len);
        let pool = if threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .thread_name(|i| format!("lylatherm-batch-{i}"))
                    .build()
                    .map_err(|e| EngineError::CountOutOfRange {
                        field: "threads",
                        value: threads,
                        allowed: format!("a count the OS can start ({e})"),
                    })?,
            )
        } else {
            None
        };
        Ok(Self { slots: (0..len).map(|_| None).collect(), pool, threads })
    }

    /// Number of slots.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// Always false: a batch has at least one slot.
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// Worker threads actually used (at most the number of slots).
    pub fn threads(&self) -> usize {
        self.threads
    }

    fn check_index(&self, index: usize) -> Result<()> {
        if index >= self.slots.len() {
            return Err(EngineError::CountOutOfRange {
                field: "index",
                value: index,
                allowed: format!("[0, {}]", self.slots.len() - 1),
            });
        }
        Ok(())
    }

    /// Puts `simulation` into slot `index` (a reset, or restoring a snapshot).
    pub fn set(&mut self, index: usize, simulation: Simulation) -> Result<()> {
        self.check_index(index)?;
        self.slots[index] = Some(simulation);
        Ok(())
    }

    /// The simulation in slot `index`, if any.
    pub fn get(&self, index: usize) -> Result<Option<&Simulation>> {
        self.check_index(index)?;
        Ok(self.slots[index].as_ref())
    }

    /// Mutable access to slot `index`, if it holds a simulation.
    pub fn get_mut(&mut self, index: usize) -> Result<Option<&mut Simulation>> {
        self.check_index(index)?;
        Ok(self.slots[index].as_mut())
    }

    /// Checks that every selected slot holds a run that can advance and that every action is
    /// in range; returns how many slots are selected.
    fn check_selected(&self, actions: &[Option<Action>]) -> Result<usize> {
        if actions.len() != self.slots.len() {
            return Err(EngineError::WrongLength { field: "actions", expected: self.slots.len(), got: actions.len() });
        }
        let mut selected = 0;
        for (index, (slot, action)) in self.slots.iter().zip(actions).enumerate() {
            if let Some(action) = action {
                let simulation = slot
                    .as_ref()
                    .ok_or_else(|| EngineError::RunFinished { reason: format!("slot {index} has not been reset") })?;
                simulation.check_can_advance()?;
                action.validate()?;
                selected += 1;
            }
        }
        Ok(selected)
    }

    /// Runs `step_one` on every slot with its action, in parallel when the pool exists and at
    /// least [`PARALLEL_MINIMUM`] slots are selected.
    fn for_each_slot<T: Send>(
        &mut self,
        actions: &[Option<Action>],
        selected: usize,
        step_one: impl Fn(usize, &mut Simulation, &Action) -> T + Sync + Send,
    ) -> Vec<Option<T>> {
        let step = |(index, (slot, action)): (usize, (&mut Option<Simulation>, &Option<Action>))| -> Option<T> {
            let action = action.as_ref()?;
            Some(step_one(index, slot.as_mut().expect("checked before stepping"), action))
        };
        match &self.pool {
            Some(pool) if selected >= PARALLEL_MINIMUM => pool.install(|| {
                self.slots.par_iter_mut().zip(actions.par_iter()).enumerate().with_max_len(1).map(step).collect()
            }),
            _ => self.slots.iter_mut().zip(actions.iter()).enumerate().map(step).collect(),
        }
    }

    /// Advances each slot `i` with `actions[i] = Some(action)` by up to `steps` inner steps
    /// holding that action; slots with `None` stay where they are. Every selected slot and
    /// action is checked first (slot filled, run not over, action in range): on error no slot
    /// has moved. Returns one entry per slot, `None` for the slots left alone.
    pub fn advance(&mut self, steps: usize, actions: &[Option<Action>]) -> Result<Vec<Option<Interval>>> {
        let selected = self.check_selected(actions)?;
        Ok(self.for_each_slot(actions, selected, |_, simulation, action| {
            simulation.advance(steps, action, None, &mut ()).expect("checked before stepping")
        }))
    }

    /// [`SimulationBatch::advance`] through the shield: each selected slot runs one
    /// [`Shield::advance`] interval with its requested action (`certifier`: the certificate of
    /// the slots' configuration, prepared). A batch whose slots hold different configurations
    /// uses [`SimulationBatch::advance_shielded_each`].
    pub fn advance_shielded(
        &mut self,
        steps: usize,
        requested: &[Option<Action>],
        shield: Shield,
        certifier: &Certifier,
        interrupt: &AtomicBool,
    ) -> Result<Vec<Option<IntervalReport>>> {
        let selected = self.check_selected(requested)?;
        let reports = self.for_each_slot(requested, selected, |_, simulation, action| {
            shield.advance(simulation, certifier, steps, action, None, interrupt)
        });
        reports.into_iter().map(|r| r.transpose()).collect()
    }

    /// [`SimulationBatch::advance_shielded`] with one certifier per slot: slot `i` is shielded
    /// by `certifiers[i]`, the prepared certificate of its own configuration (a batch of
    /// instances: each slot's plant, scenario and law have their own admissible `kT`). Every
    /// selected slot's certifier must be of the configuration its run holds; this, the length
    /// of `certifiers` and everything [`SimulationBatch::advance`] checks are checked before
    /// any slot moves. Slot `i`'s bits equal a lone run shielded by `certifiers[i]`.
    pub fn advance_shielded_each<C: Borrow<Certifier> + Sync>(
        &mut self,
        steps: usize,
        requested: &[Option<Action>],
        shield: Shield,
        certifiers: &[C],
        interrupt: &AtomicBool,
    ) -> Result<Vec<Option<IntervalReport>>> {
        if certifiers.len() != self.slots.len() {
            return Err(EngineError::WrongLength {
                field: "certifiers",
                expected: self.slots.len(),
                got: certifiers.len(),
            });
        }
        let selected = self.check_selected(requested)?;
        for (index, (slot, action)) in self.slots.iter().zip(requested).enumerate() {
            if let (Some(simulation), Some(_)) = (slot, action) {
                if simulation.config() != certifiers[index].borrow().config() {
                    return Err(EngineError::RunFinished {
                        reason: format!("slot {index}'s certifier is of another configuration than its run"),
                    });
                }
            }
        }
        let reports = self.for_each_slot(requested, selected, |index, simulation, action| {
            shield.advance(simulation, certifiers[index].borrow(), steps, action, None, interrupt)
        });
        reports.into_iter().map(|r| r.transpose()).collect()
    }
}
