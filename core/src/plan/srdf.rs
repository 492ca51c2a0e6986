//! The link pairs a SRDF (MoveIt's Semantic Robot Description Format) declares unable to
//! collide: `<disable_collisions link1="..." link2="..." reason="..."/>`. Everything else in
//! the file is ignored.

use std::collections::BTreeSet;
use std::path::Path;

use super::PlanError;

/// Unordered pairs of link names left out of self-collision checking.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AllowedPairs {
    pairs: BTreeSet<(String, String)>,
}

impl AllowedPairs {
    pub fn load(path: &Path) -> Result<Self, PlanError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| PlanError::Io { file: file.clone(), source })?;
        Self::parse(&text, &file)
    }

    /// Parses the text of a SRDF; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Self, PlanError> {
        let err = |message: String| PlanError::Srdf { file: file.to_owned(), message };
        let doc = roxmltree::Document::parse(text).map_err(|e| err(format!("not XML: {e}")))?;
        let mut out = Self::default();
        for node in doc.descendants().filter(|n| n.has_tag_name("disable_collisions")) {
            let line = doc.text_pos_at(node.range().start).row;
            let attr = |name: &str| {
                node.attribute(name).ok_or_else(|| err(format!("line {line}: disable_collisions without {name}")))
            };
            out.insert(attr("link1")?, attr("link2")?);
        }
        Ok(out)
    }

    pub fn insert(&mut self, a: &str, b: &str) {
        self.pairs.insert(Self::key(a, b));
    }

    pub fn contains(&self, a: &str, b: &str) -> bool {
        self.pairs.contains(&Self::key(a, b))
    }

    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    fn key(a: &str, b: &str) -> (String, String) {
        if a <= b { (a.to_owned(), b.to_owned()) } else { (b.to_owned(), a.to_owned()) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_are_unordered_and_errors_name_the_line() {
        let p = AllowedPairs::parse(
            r#"<robot><disable_collisions link1="a" link2="b" reason="Adjacent"/></robot>"#,
            "r.srdf",
        )
        .unwrap();
        assert!(p.contains("b", "a") && p.contains("a", "b") && !p.contains("a", "c"));
        let e = AllowedPairs::parse("<robot>\n<disable_collisions link1=\"a\"/></robot>", "r.srdf").unwrap_err();
        assert_eq!(e.to_string(), "r.srdf: line 2: disable_collisions without link2");
        assert!(AllowedPairs::parse("<robot", "r.srdf").unwrap_err().to_string().starts_with("r.srdf: not XML"));
    }

    #[test]
    fn the_benchmark_srdf_loads() {
        let p =
            AllowedPairs::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/benchmarks/mbm-ur5/ur5.srdf"))
                .unwrap();
        assert!(p.contains("shoulder_link", "upper_arm_link"));
        assert!(p.len() > 20);
    }
}
