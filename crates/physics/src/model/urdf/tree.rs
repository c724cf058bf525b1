//! The link tree of a URDF: structural checks (names defined once, parents defined, one
//! parent per link, no cycle), the root, the object link and the path between them.

use super::super::ModelError;
use std::collections::HashMap;
use urdf_rs::{Joint, JointType, Link, Robot};

/// A checked URDF link tree.
pub(super) struct Tree<'a> {
    /// The document.
    pub robot: &'a Robot,
    /// The joint whose child is the link, by link name.
    parent: HashMap<&'a str, &'a Joint>,
    /// The joints whose parent is the link, in document order, by link name.
    children: HashMap<&'a str, Vec<&'a Joint>>,
    links: HashMap<&'a str, &'a Link>,
}

impl<'a> Tree<'a> {
    /// Checks that every link and joint is defined once, every joint's links exist, no
    /// link has two parents and no joints form a cycle.
    pub fn new(robot: &'a Robot) -> Result<Self, ModelError> {
        let mut links = HashMap::new();
        for l in &robot.links {
            if links.insert(l.name.as_str(), l).is_some() {
                return Err(ModelError::new(&l.name, "name", "link is defined twice"));
            }
        }
        let mut parent: HashMap<&str, &Joint> = HashMap::new();
        let mut children: HashMap<&str, Vec<&Joint>> = HashMap::new();
        for (i, j) in robot.joints.iter().enumerate() {
            if robot.joints[..i].iter().any(|o| o.name == j.name) {
                return Err(ModelError::new(&j.name, "name", "joint is defined twice"));
            }
            if !links.contains_key(j.parent.link.as_str()) {
                return Err(ModelError::new(
                    &j.name,
                    "parent",
                    format!("parent link '{}' is not defined", j.parent.link),
                ));
            }
            if !links.contains_key(j.child.link.as_str()) {
                return Err(ModelError::new(
                    &j.name,
                    "child",
                    format!("child link '{}' is not defined", j.child.link),
                ));
            }
            if let Some(other) = parent.insert(j.child.link.as_str(), j) {
                return Err(ModelError::new(
                    &j.child.link,
                    "parent",
                    format!(
                        "link is the child of two joints ('{}' and '{}')",
                        other.name, j.name
                    ),
                ));
            }
            children.entry(j.parent.link.as_str()).or_default().push(j);
        }
        let t = Self {
            robot,
            parent,
            children,
            links,
        };
        t.check_no_cycle()?;
        Ok(t)
    }

    /// Errors naming the links of a cycle, if the joints form one.
    fn check_no_cycle(&self) -> Result<(), ModelError> {
        for start in &self.robot.links {
            let mut seen: Vec<&str> = vec![start.name.as_str()];
            let mut cur = start.name.as_str();
            while let Some(j) = self.parent.get(cur) {
                cur = j.parent.link.as_str();
                if let Some(k) = seen.iter().position(|s| *s == cur) {
                    let mut cycle: Vec<&str> = seen[k..].to_vec();
                    cycle.reverse();
                    cycle.push(cur);
                    return Err(ModelError::new(
                        cur,
                        "parent",
                        format!("the joints form a cycle ({})", cycle.join(" -> ")),
                    ));
                }
                seen.push(cur);
            }
        }
        Ok(())
    }

    /// The link named `name`.
    pub fn link(&self, name: &str) -> Option<&'a Link> {
        self.links.get(name).copied()
    }

    /// The joints out of the link `name`, in document order.
    pub fn children(&self, name: &str) -> &[&'a Joint] {
        self.children.get(name).map_or(&[], Vec::as_slice)
    }

    /// The joint into the link `name` (`None` for the root).
    pub fn parent_joint(&self, name: &str) -> Option<&'a Joint> {
        self.parent.get(name).copied()
    }

    /// The one link that is no joint's child: the spacecraft.
    pub fn root(&self, model_name: &str) -> Result<&'a Link, ModelError> {
        let roots: Vec<&Link> = self
            .robot
            .links
            .iter()
            .filter(|l| !self.parent.contains_key(l.name.as_str()))
            .collect();
        match roots.as_slice() {
            [] => Err(ModelError::new(model_name, "link", "the URDF has no links")),
            [root] => Ok(*root),
            many => {
                let names: Vec<&str> = many.iter().map(|l| l.name.as_str()).collect();
                Err(ModelError::new(
                    names[0],
                    "root",
                    format!(
                        "several root links ({}): the model needs one spacecraft",
                        names.join(", ")
                    ),
                ))
            }
        }
    }

    /// Whether `link` or any link below it has a positive mass.
    fn carries_mass(&self, link: &Link) -> bool {
        link.inertial.mass.value > 0.0
            || self
                .children(&link.name)
                .iter()
                .filter_map(|j| self.link(&j.child.link))
                .any(|c| self.carries_mass(c))
    }

    /// The object link: `named`, else the default rule (module docs).
    pub fn object_link(&self, root: &Link, named: Option<&str>) -> Result<&'a Link, ModelError> {
        if let Some(name) = named {
            let link = self.link(name).ok_or_else(|| {
                ModelError::new(name, "object_link", "no link of the URDF has this name")
            })?;
            if link.name == root.name {
                return Err(ModelError::new(
                    name,
                    "object_link",
                    "is the root link (the spacecraft)",
                ));
            }
            return Ok(link);
        }
        let candidates: Vec<&Link> = self
            .robot
            .links
            .iter()
            .filter(|l| {
                self.parent_joint(&l.name)
                    .is_some_and(|j| j.joint_type == JointType::Fixed)
                    && l.inertial.mass.value > 0.0
                    && !self
                        .children(&l.name)
                        .iter()
                        .filter_map(|j| self.link(&j.child.link))
                        .any(|c| self.carries_mass(c))
            })
            .collect();
        match candidates.as_slice() {
            [one] => Ok(*one),
            [] => Err(ModelError::new(
                &root.name,
                "object_link",
                "no link qualifies as the object (a link with a positive mass, fixed to its \
                 parent, with no massive link below it): name it with --object-link NAME \
                 or object_link in the scenario",
            )),
            many => {
                let names: Vec<&str> = many.iter().map(|l| l.name.as_str()).collect();
                Err(ModelError::new(
                    names[0],
                    "object_link",
                    format!(
                        "{} links could be the object ({}): choose one with --object-link \
                         NAME or object_link in the scenario",
                        many.len(),
                        names.join(", ")
                    ),
                ))
            }
        }
    }

    /// The joints from `root` to `object`, root first; checks that each can be on the
    /// chain (revolute, continuous or fixed, not mimic), at least one moves, and the
    /// object hangs by fixed joints after the last one that does.
    pub fn path(&self, root: &Link, object: &Link) -> Result<Vec<&'a Joint>, ModelError> {
        let mut path = Vec::new();
        let mut cur = object.name.as_str();
        while let Some(j) = self.parent_joint(cur) {
            path.push(j);
            cur = j.parent.link.as_str();
        }
        if cur != root.name {
            return Err(ModelError::new(
                &object.name,
                "parent",
                format!("is not below the root link '{}'", root.name),
            ));
        }
        path.reverse();
        for j in &path {
            match j.joint_type {
                JointType::Revolute | JointType::Continuous | JointType::Fixed => {}
                ref other => {
                    return Err(ModelError::new(
                        &j.name,
                        "type",
                        format!(
                            "a {} joint is on the chain from '{}' to the object '{}': only \
                             revolute, continuous and fixed joints can be",
                            format!("{other:?}").to_lowercase(),
                            root.name,
                            object.name
                        ),
                    ));
                }
            }
            if let Some(m) = &j.mimic
                && j.joint_type != JointType::Fixed
            {
                return Err(ModelError::new(
                    &j.name,
                    "mimic",
                    format!(
                        "mimics '{}' but is on the chain to the object: the chain's joints \
                         must move independently",
                        m.joint
                    ),
                ));
            }
        }
        match path.iter().rposition(|j| j.joint_type != JointType::Fixed) {
            None => Err(ModelError::new(
                &object.name,
                "parent",
                format!(
                    "no revolute joint between the root '{}' and the object",
                    root.name
                ),
            )),
            Some(k) if k + 1 == path.len() => Err(ModelError::new(
                &path[k].name,
                "type",
                format!(
                    "is a moving joint into the object link '{}': the object must hang on                      the last link by a fixed joint",
                    object.name
                ),
            )),
            Some(_) => Ok(path),
        }
    }
}
