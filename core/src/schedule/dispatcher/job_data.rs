//! Alg. 1's `setChangeJobData`: how a failure (line 11) or a change (line 14) alters the job
//! the dispatcher re-solves.

use super::Dispatcher;
use crate::schedule::events::Change;
use crate::schedule::job::{TASK_COST, TASK_TIME_S, in_range};
use crate::schedule::record::Cause;
use crate::schedule::{Actor, FailurePolicy, ScheduleError, Task};

impl Dispatcher {
    /// A task joins the job; it must be valid on its own (see [`Dispatcher::apply`] for its
    /// precedences).
    fn add_task(&mut self, task: Task) -> Result<usize, ScheduleError> {
        if self.job.index_of(&task.id).is_some() {
            return Err(ScheduleError::Invalid(format!("task {:?} is added but exists already", task.id)));
        }
        task.check(&format!("task {:?} (added)", task.id)).map_err(ScheduleError::Invalid)?;
        self.job.tasks.push(task);
        self.done.push(false);
        self.abandoned.push(false);
        Ok(self.job.tasks.len() - 1)
    }

    /// Marks `lost` and everything that depends on them as not to be done.
    fn abandon(&mut self, mut lost: Vec<usize>) {
        while let Some(i) = lost.pop() {
            if self.abandoned[i] {
                continue;
            }
            self.abandoned[i] = true;
            let id = self.job.tasks[i].id.clone();
            lost.extend((0..self.job.tasks.len()).filter(|&j| self.job.tasks[j].after.contains(&id)));
        }
    }

    /// Alg. 1, line 11: `setChangeJobData` for a failure of `failed` by `by`, by its policy
    /// (`None`: unplanned, see [`DispatchInput::Failed`](super::DispatchInput::Failed)).
    pub(super) fn fail(
        &mut self,
        failed: usize,
        by: Actor,
        policy: Option<FailurePolicy>,
    ) -> Result<(), ScheduleError> {
        let remaining = self.remaining();
        match policy {
            None => {
                let task = &mut self.job.tasks[failed];
                if task.capability(by.other()).is_some() {
                    *task.capability_mut(by) = None;
                } else {
                    self.abandon(vec![failed]);
                }
            }
            Some(FailurePolicy::Recovery(t)) => {
                let id = t.id.clone();
                self.add_task(Task { after: Vec::new(), ..t })?;
                for i in remaining {
                    self.job.tasks[i].after.push(id.clone());
                }
                let task = &mut self.job.tasks[failed];
                if task.capability(by.other()).is_some() {
                    *task.capability_mut(by) = None;
                }
            }
            Some(FailurePolicy::Assistance(t)) => {
                let id = t.id.clone();
                self.add_task(Task { after: Vec::new(), ..t })?;
                self.job.tasks[failed].after.push(id);
            }
            Some(FailurePolicy::Shutdown(t)) => {
                let id = t.id.clone();
                self.add_task(Task { after: Vec::new(), robot: None, ..t })?;
                for &i in &remaining {
                    self.job.tasks[i].robot = None;
                    self.job.tasks[i].after.push(id.clone());
                }
                // What the human cannot do is lost, and so is everything after it.
                let lost = remaining.iter().copied().filter(|&i| self.job.tasks[i].human.is_none()).collect();
                self.abandon(lost);
            }
        }
        Ok(())
    }

    /// Alg. 1, line 14: a change of the job data. Returns the cause for the record.
    pub(super) fn change(&mut self, c: &Change) -> Result<Cause, ScheduleError> {
        match c {
            Change::Add(t) => {
                self.add_task(t.clone())?;
                Ok(Cause::TaskAdded { task: t.id.clone() })
            }
            Change::TimeUpdate { task, actor, time_s, cost } => {
                let key = |name: &str| format!("time_update of task {task:?}: {name}");
                in_range(TASK_TIME_S, *time_s, || key("time_s")).map_err(ScheduleError::Invalid)?;
                if let Some(c) = cost {
                    in_range(TASK_COST, *c, || key("cost")).map_err(ScheduleError::Invalid)?;
                }
                let i = self
                    .job
                    .index_of(task)
                    .ok_or_else(|| ScheduleError::Invalid(format!("time_update: unknown task {task:?}")))?;
                let cap = self.job.tasks[i].capability_mut(*actor);
                let Some(cap) = cap.as_mut() else {
                    return Err(ScheduleError::Invalid(format!(
                        "time_update: the {} cannot do task {task:?}",
                        actor.name()
                    )));
                };
                cap.time_s = *time_s;
                if let Some(c) = cost {
                    cap.cost = *c;
                }
                Ok(Cause::TimeUpdated { task: task.clone(), actor: *actor, time_s: *time_s })
            }
        }
    }
}
