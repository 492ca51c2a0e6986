//! The job's precedence graph: topological order, levels and the longest path.

use super::{Job, ScheduleError};

/// The precedence DAG of a job over task indices.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Dag {
    pub preds: Vec<Vec<usize>>,
    pub succs: Vec<Vec<usize>>,
    /// A topological order (Kahn's algorithm, smallest index first: deterministic).
    pub order: Vec<usize>,
    /// Nodes on the longest path ending at each task, itself included (1 for a source).
    pub depth: Vec<usize>,
    /// Nodes on the longest path starting at each task, itself included (1 for a sink).
    pub height: Vec<usize>,
}

impl Dag {
    pub fn new(job: &Job) -> Result<Dag, ScheduleError> {
        let n = job.tasks.len();
        let mut preds = vec![Vec::new(); n];
        let mut succs = vec![Vec::new(); n];
        for (i, j) in job.edges()? {
            if !preds[j].contains(&i) {
                preds[j].push(i);
                succs[i].push(j);
            }
        }
        let mut indegree: Vec<usize> = preds.iter().map(Vec::len).collect();
        let mut ready: std::collections::BTreeSet<usize> = (0..n).filter(|&i| indegree[i] == 0).collect();
        let mut order = Vec::with_capacity(n);
        while let Some(i) = ready.pop_first() {
            order.push(i);
            for &j in &succs[i] {
                indegree[j] -= 1;
                if indegree[j] == 0 {
                    ready.insert(j);
                }
            }
        }
        if order.len() < n {
            return Err(ScheduleError::Cycle(find_cycle(job, &succs, &indegree)));
        }
        let mut depth = vec![1usize; n];
        for &i in &order {
            for &j in &succs[i] {
                depth[j] = depth[j].max(depth[i] + 1);
            }
        }
        let mut height = vec![1usize; n];
        for &i in order.iter().rev() {
            for &j in &succs[i] {
                height[i] = height[i].max(height[j] + 1);
            }
        }
        Ok(Dag { preds, succs, order, depth, height })
    }

    /// LP: the number of nodes on the longest path.
    pub fn longest_path(&self) -> usize {
        self.depth.iter().copied().max().unwrap_or(0)
    }

    /// L = LP + 1, the number of levels of Eq. 16 (paper Sec. VI-A1).
    pub fn levels(&self) -> usize {
        self.longest_path() + 1
    }

    /// The levels task `i` can take among `levels`, 1-based and inclusive: after its longest
    /// chain of predecessors, and early enough for its longest chain of successors.
    pub fn window(&self, i: usize, levels: usize) -> (usize, usize) {
        (self.depth[i], levels + 1 - self.height[i])
    }

    /// Whether `a` must precede `b` or `b` precede `a` (through any path).
    pub fn related(&self, a: usize, b: usize) -> bool {
        self.reaches(a, b) || self.reaches(b, a)
    }

    fn reaches(&self, from: usize, to: usize) -> bool {
        let mut stack = vec![from];
        let mut seen = vec![false; self.succs.len()];
        while let Some(i) = stack.pop() {
            if i == to {
                return true;
            }
            for &j in &self.succs[i] {
                if !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
        false
    }
}

/// A cycle among the tasks Kahn's algorithm could not order, as `a -> b -> ... -> a`.
///
/// Every unordered task has an unordered predecessor, so walking from one to a predecessor
/// of it, again and again, must come back to a task already seen: that closes the cycle.
fn find_cycle(job: &Job, succs: &[Vec<usize>], indegree: &[usize]) -> String {
    let stuck: Vec<bool> = indegree.iter().map(|&d| d > 0).collect();
    let mut preds = vec![Vec::new(); succs.len()];
    for (i, ss) in succs.iter().enumerate() {
        for &j in ss {
            preds[j].push(i);
        }
    }
    let start = stuck.iter().position(|&s| s).unwrap_or(0);
    let mut path = vec![start];
    let mut pos = vec![usize::MAX; succs.len()];
    pos[start] = 0;
    let mut cur = start;
    while let Some(&prev) = preds[cur].iter().find(|&&p| stuck[p]) {
        if pos[prev] != usize::MAX {
            // The walk went backwards; reversed, it reads in the order of the precedences.
            let mut cycle: Vec<usize> = path[pos[prev]..].to_vec();
            cycle.reverse();
            cycle.push(cycle[0]);
            return cycle.iter().map(|&i| job.tasks[i].id.as_str()).collect::<Vec<_>>().join(" -> ");
        }
        pos[prev] = path.len();
        path.push(prev);
        cur = prev;
    }
    job.tasks[start].id.clone()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mockup_levels() {
        let job =
            Job::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/jobs/mockup.toml")).unwrap();
        let dag = Dag::new(&job).unwrap();
        assert_eq!(dag.longest_path(), 6, "1 -> 5 -> 3 -> 2 -> 8 -> 4");
        assert_eq!(dag.levels(), 7);
        let t3 = job.index_of("3").unwrap();
        assert_eq!(dag.window(t3, 7), (3, 4));
        assert!(dag.related(job.index_of("1").unwrap(), job.index_of("4").unwrap()));
        assert!(!dag.related(job.index_of("5").unwrap(), job.index_of("11").unwrap()));
    }
}
