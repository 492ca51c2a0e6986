//! The dispatch order of a plan: per level and actor for Eq. 16, per actor for the baseline.

use std::collections::VecDeque;

use super::{Actor, Plan, SchedulerKind};

/// What each actor does next under the current plan, over full-job task indices.
#[derive(Debug, Clone)]
pub(super) enum Queues {
    /// `queues[l][actor]`; `current` is the plan-local level being executed and `base` the
    /// executed levels before this plan.
    Levels {
        queues: Vec<[VecDeque<usize>; 2]>,
        current: usize,
        base: usize,
    },
    Sequences {
        queues: [VecDeque<usize>; 2],
    },
}

impl Queues {
    /// Nothing to do, for `kind`.
    pub(super) fn empty(kind: SchedulerKind, base: usize) -> Queues {
        if kind.is_levels() {
            Queues::Levels { queues: Vec::new(), current: 0, base }
        } else {
            Queues::Sequences { queues: [VecDeque::new(), VecDeque::new()] }
        }
    }

    /// The order of `plan`, its task `k` being job task `map(k)`.
    pub(super) fn of(plan: &Plan, map: impl Fn(usize) -> usize, base: usize) -> Queues {
        match plan {
            Plan::Levels(p) => Queues::Levels {
                queues: p
                    .levels
                    .iter()
                    .map(|(h, r)| [h.iter().map(|&i| map(i)).collect(), r.iter().map(|&i| map(i)).collect()])
                    .collect(),
                current: 0,
                base,
            },
            Plan::Sequence(p) => {
                let q = |a: Actor| p.sequence(a).iter().map(|s| map(s.task)).collect();
                Queues::Sequences { queues: [q(Actor::Human), q(Actor::Robot)] }
            }
        }
    }

    /// Every task queued.
    pub(super) fn tasks(&self) -> impl Iterator<Item = usize> + '_ {
        let levels: &[[VecDeque<usize>; 2]] = match self {
            Queues::Levels { queues, .. } => queues,
            Queues::Sequences { queues } => std::slice::from_ref(queues),
        };
        levels.iter().flatten().flatten().copied()
    }

    /// The executed levels this plan's predecessors and this plan have consumed; `base`
    /// for the sequences, which have none.
    pub(super) fn consumed_levels(&self, base: usize) -> usize {
        match self {
            Queues::Levels { current, base, .. } => base + current,
            Queues::Sequences { .. } => base,
        }
    }

    /// `actor`'s next task and its plan-local level.
    pub(super) fn next(&self, actor: Actor) -> Option<(usize, usize)> {
        match self {
            Queues::Levels { queues, current, .. } => {
                queues.get(*current).and_then(|q| q[actor as usize].front()).map(|&i| (i, *current))
            }
            Queues::Sequences { queues } => queues[actor as usize].front().map(|&i| (i, 0)),
        }
    }

    pub(super) fn pop(&mut self, actor: Actor) {
        match self {
            Queues::Levels { queues, current, .. } => {
                if let Some(q) = queues.get_mut(*current) {
                    q[actor as usize].pop_front();
                }
            }
            Queues::Sequences { queues } => {
                queues[actor as usize].pop_front();
            }
        }
    }

    /// Alg. 1, lines 18-20: the current level ends when neither actor has a task of it left,
    /// queued or running (`busy`: the plan-local levels of the running tasks).
    pub(super) fn advance(&mut self, busy: &[usize]) -> bool {
        match self {
            Queues::Levels { queues, current, .. } => {
                let done = queues.get(*current).is_some_and(|q| q.iter().all(VecDeque::is_empty));
                if done && !busy.contains(current) {
                    *current += 1;
                    true
                } else {
                    false
                }
            }
            Queues::Sequences { .. } => false,
        }
    }
}
