//! A TF tree: the static transforms (`/tf_static`, and any fixed frames given by the model)
//! and a bounded history of each dynamic edge (`/tf`), looked up between any two frames at
//! a time. Each frame has one parent (as in ROS); a lookup walks both frames up to their
//! root and composes, interpolating each dynamic edge at the time (translation linear,
//! rotation slerp; a sample at exactly that time is used as is). Never extrapolates.
//! See docs/design.md section 18.

use crate::decode::Transform;
use nalgebra::{Isometry3, Translation3};
use std::collections::{BTreeMap, BTreeSet, VecDeque};

/// A lookup that cannot succeed: one line naming the frames.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TfError {
    /// A frame never appeared in any transform.
    #[error("frame `{frame}` never appears in {sources}; known frames: {known}")]
    UnknownFrame {
        /// The frame asked for.
        frame: String,
        /// Where transforms come from (topics).
        sources: String,
        /// Every frame seen.
        known: String,
    },
    /// Both frames are known but no chain of transforms connects them.
    #[error(
        "no transform chain from `{from}` to `{to}`: `{from}` ends at root `{from_root}`, `{to}` at root `{to_root}` (missing link); known frames: {known}"
    )]
    NotConnected {
        /// Source frame.
        from: String,
        /// Target frame.
        to: String,
        /// Root of the source's chain.
        from_root: String,
        /// Root of the target's chain.
        to_root: String,
        /// Every frame seen.
        known: String,
    },
}

/// The result of a timed lookup.
#[derive(Debug, Clone, PartialEq)]
pub enum Lookup {
    /// The transform `target <- source` (maps source coordinates into target ones).
    Found(Isometry3<f64>),
    /// A dynamic edge has no sample at or after the time yet: ask again later.
    Pending,
    /// A dynamic edge's first sample is after the time: never resolvable.
    Before,
}

#[derive(Debug, Clone, PartialEq)]
struct Edge {
    parent: String,
    /// Static: one entry (time ignored). Dynamic: time-ordered samples.
    samples: VecDeque<(u64, Isometry3<f64>)>,
    dynamic: bool,
}

/// The tree (see the module docs).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TfTree {
    edges: BTreeMap<String, Edge>,
    frames: BTreeSet<String>,
    /// Topics the transforms come from, for error messages.
    pub sources: Vec<String>,
}

/// The isometry `parent <- child` of a transform.
pub fn isometry(t: &Transform) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(t.translation), t.rotation)
}

impl TfTree {
    /// Adds a static transform (replacing an earlier one for the same child).
    pub fn add_static(&mut self, t: &Transform) {
        self.frames.insert(t.parent.clone());
        self.frames.insert(t.child.clone());
        let mut samples = VecDeque::new();
        samples.push_back((0, isometry(t)));
        self.edges.insert(
            t.child.clone(),
            Edge {
                parent: t.parent.clone(),
                samples,
                dynamic: false,
            },
        );
    }

    /// Adds a dynamic sample at `time_ns` (a sample older than the edge's newest is
    /// dropped; returns false then).
    pub fn add_dynamic(&mut self, t: &Transform, time_ns: u64) -> bool {
        self.frames.insert(t.parent.clone());
        self.frames.insert(t.child.clone());
        let e = self.edges.entry(t.child.clone()).or_insert_with(|| Edge {
            parent: t.parent.clone(),
            samples: VecDeque::new(),
            dynamic: true,
        });
        if !e.dynamic {
            // A frame published on /tf after /tf_static: the dynamic one wins.
            e.samples.clear();
            e.dynamic = true;
        }
        e.parent = t.parent.clone();
        if e.samples.back().is_some_and(|(s, _)| *s >= time_ns) {
            return false;
        }
        e.samples.push_back((time_ns, isometry(t)));
        true
    }

    /// Every frame seen, comma-separated (for errors).
    pub fn known(&self) -> String {
        if self.frames.is_empty() {
            "(none)".into()
        } else {
            self.frames.iter().cloned().collect::<Vec<_>>().join(", ")
        }
    }

    /// True once `frame` appeared in a transform.
    pub fn has_frame(&self, frame: &str) -> bool {
        self.frames.contains(frame)
    }

    /// The chain of `frame` up to its root: (frame, parent) pairs, then the root.
    fn chain<'a>(&'a self, frame: &'a str) -> (Vec<&'a str>, String) {
        let mut out = Vec::new();
        let mut cur = frame;
        while let Some(e) = self.edges.get(cur) {
            if out.contains(&cur) || out.len() > 64 {
                break;
            }
            out.push(cur);
            cur = &e.parent;
        }
        (out, cur.to_owned())
    }

    /// The root of `frame`'s chain (itself when it has no parent).
    pub fn root(&self, frame: &str) -> String {
        self.chain(frame).1
    }

    /// The parent of `frame`, if it has one.
    pub fn parent(&self, frame: &str) -> Option<String> {
        self.edges.get(frame).map(|e| e.parent.clone())
    }

    /// The top of `frame`'s static chain (the first ancestor reached through static edges
    /// only that has no static parent); `None` when `frame` has no static parent.
    pub fn static_top(&self, frame: &str) -> Option<String> {
        self.static_top_ref(frame).map(str::to_owned)
    }

    /// [`TfTree::static_top`], borrowed from the tree (no allocation: the pipeline asks
    /// for every wrench message's frame).
    pub fn static_top_ref(&self, frame: &str) -> Option<&str> {
        let mut cur = None;
        for _ in 0..64 {
            match self.edges.get(cur.unwrap_or(frame)) {
                Some(e) if !e.dynamic => cur = Some(e.parent.as_str()),
                _ => break,
            }
        }
        cur
    }

    /// The children of the dynamic edges (frames moved by `/tf`), in name order.
    pub fn dynamic_children(&self) -> Vec<String> {
        self.edges
            .iter()
            .filter(|(_, e)| e.dynamic)
            .map(|(c, _)| c.clone())
            .collect()
    }

    /// True when `frame`'s own edge (to its parent) is dynamic.
    pub fn is_dynamic_edge(&self, frame: &str) -> bool {
        self.edges.get(frame).is_some_and(|e| e.dynamic)
    }

    /// True when the chain from `frame` to its root has a dynamic edge.
    pub fn is_dynamic(&self, frame: &str) -> bool {
        self.chain(frame).0.iter().any(|c| self.edges[*c].dynamic)
    }

    fn check(&self, frame: &str) -> Result<(), TfError> {
        if self.frames.contains(frame) {
            Ok(())
        } else {
            Err(TfError::UnknownFrame {
                frame: frame.into(),
                sources: if self.sources.is_empty() {
                    "the transforms".into()
                } else {
                    self.sources.join(", ")
                },
                known: self.known(),
            })
        }
    }

    fn to_root(&self, chain: &[&str], time_ns: u64) -> Lookup {
        let mut acc = Isometry3::identity();
        for c in chain {
            let e = &self.edges[*c];
            let iso = if e.dynamic {
                match interpolate(&e.samples, time_ns) {
                    Lookup::Found(i) => i,
                    other => return other,
                }
            } else {
                e.samples[0].1
            };
            acc = iso * acc;
        }
        Lookup::Found(acc)
    }

    /// The transform `target <- source` at `time_ns` (static edges at any time).
    pub fn lookup(&self, target: &str, source: &str, time_ns: u64) -> Result<Lookup, TfError> {
        if target == source {
            return Ok(Lookup::Found(Isometry3::identity()));
        }
        self.check(source)?;
        self.check(target)?;
        let (cs, rs) = self.chain(source);
        let (ct, rt) = self.chain(target);
        if rs != rt {
            return Err(TfError::NotConnected {
                from: source.into(),
                to: target.into(),
                from_root: rs,
                to_root: rt,
                known: self.known(),
            });
        }
        // Compose only up to the lowest common ancestor, so a static relation below a
        // moving frame needs no sample of the moving edge.
        let path = |c: &[&str], r: &str| -> Vec<String> {
            let mut v: Vec<String> = c.iter().map(|x| (*x).to_owned()).collect();
            v.push(r.to_owned());
            v
        };
        let (ps, pt) = (path(&cs, &rs), path(&ct, &rt));
        let lca = ps
            .iter()
            .position(|f| pt.contains(f))
            .unwrap_or(ps.len() - 1);
        let lca_t = pt
            .iter()
            .position(|f| *f == ps[lca])
            .unwrap_or(pt.len() - 1);
        let a = self.to_root(&cs[..lca.min(cs.len())], time_ns);
        let b = self.to_root(&ct[..lca_t.min(ct.len())], time_ns);
        Ok(match (a, b) {
            (Lookup::Found(a), Lookup::Found(b)) => Lookup::Found(b.inverse() * a),
            (Lookup::Before, _) | (_, Lookup::Before) => Lookup::Before,
            _ => Lookup::Pending,
        })
    }

    /// Drops dynamic samples no longer needed for lookups at or after `time_ns` (keeps
    /// the last one at or before it).
    pub fn prune(&mut self, time_ns: u64) {
        for e in self.edges.values_mut().filter(|e| e.dynamic) {
            while e.samples.len() > 1 && e.samples[1].0 <= time_ns {
                e.samples.pop_front();
            }
        }
    }
}

/// The body (base) frame a TF tree implies when no mapping names it, and why: among the
/// children of the dynamic edges, the one an Imu frame hangs on by static edges (the Imu
/// rides on the body), else `base_link` (REP 105), else the one whose name contains
/// `base`, else the only one that moves nothing below it. `Err` lists the candidates when
/// none of these decides (empty: no dynamic edge yet). See docs/design.md section 18.
pub fn body_frame(tree: &TfTree, imu_frame: Option<&str>) -> Result<(String, String), Vec<String>> {
    let cands = tree.dynamic_children();
    let imu_top = imu_frame.map(|f| tree.static_top(f).unwrap_or_else(|| f.to_owned()));
    if let Some(f) = imu_top.filter(|f| cands.contains(f)) {
        let why = format!(
            "the Imu's frame `{}` is fixed to it",
            imu_frame.unwrap_or("")
        );
        return Ok((f, why));
    }
    if cands.iter().any(|c| c == "base_link") {
        return Ok((
            "base_link".into(),
            "the REP 105 name among the TF children".into(),
        ));
    }
    let named: Vec<_> = cands.iter().filter(|c| c.contains("base")).collect();
    if let [one] = named.as_slice() {
        return Ok(((*one).clone(), "the one TF child named `base...`".into()));
    }
    let leaves: Vec<_> = cands
        .iter()
        .filter(|c| {
            !cands
                .iter()
                .any(|d| tree.parent(d).as_deref() == Some(c.as_str()))
        })
        .collect();
    match leaves.as_slice() {
        [one] => Ok(((*one).clone(), "the lowest frame the TF chain moves".into())),
        _ => Err(cands),
    }
}

fn interpolate(s: &VecDeque<(u64, Isometry3<f64>)>, t: u64) -> Lookup {
    let Some(first) = s.front() else {
        return Lookup::Pending;
    };
    if t < first.0 {
        return Lookup::Before;
    }
    let k = s.partition_point(|(ts, _)| *ts <= t);
    let (t0, a) = s[k - 1];
    if t0 == t {
        return Lookup::Found(a);
    }
    let Some(&(t1, b)) = s.get(k) else {
        return Lookup::Pending;
    };
    let f = (t - t0) as f64 / (t1 - t0) as f64;
    let tr = a.translation.vector.lerp(&b.translation.vector, f);
    let rot = a.rotation.slerp(&b.rotation, f);
    Lookup::Found(Isometry3::from_parts(Translation3::from(tr), rot))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};

    fn tf(parent: &str, child: &str, x: f64, yaw: f64) -> Transform {
        Transform {
            stamp_ns: None,
            parent: parent.into(),
            child: child.into(),
            translation: Vector3::new(x, 0.0, 0.0),
            rotation: UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
        }
    }

    #[test]
    fn chain_composes_and_errors_name_frames() {
        let mut t = TfTree::default();
        t.add_static(&tf("map", "odom", 1.0, std::f64::consts::FRAC_PI_2));
        t.add_dynamic(&tf("odom", "base_link", 2.0, 0.0), 10);
        t.add_dynamic(&tf("odom", "base_link", 4.0, 0.0), 20);
        t.add_static(&tf("wrist_link", "ft_sensor", 0.5, 0.0));
        let Ok(Lookup::Found(i)) = t.lookup("map", "base_link", 15) else {
            panic!()
        };
        // odom x axis is map y: base at odom (3, 0, 0) is map (1, 3, 0).
        assert!((i.translation.vector - Vector3::new(1.0, 3.0, 0.0)).norm() < 1e-12);
        assert_eq!(t.lookup("map", "base_link", 25), Ok(Lookup::Pending));
        assert_eq!(t.lookup("map", "base_link", 5), Ok(Lookup::Before));
        let e = t.lookup("map", "ft_sensor", 15).unwrap_err().to_string();
        assert!(
            e.contains("ft_sensor") && e.contains("wrist_link") && e.contains("map"),
            "{e}"
        );
        let e = t.lookup("map", "camera", 15).unwrap_err().to_string();
        assert!(e.contains("`camera` never appears"), "{e}");
    }

    #[test]
    fn body_frame_by_imu_name_or_lowest_moving_frame() {
        let mut t = TfTree::default();
        t.add_static(&tf("map", "odom", 1.0, 0.0));
        t.add_dynamic(&tf("odom", "body", 2.0, 0.0), 10);
        t.add_dynamic(&tf("body", "arm", 0.5, 0.0), 10);
        t.add_static(&tf("body", "imu", 0.1, 0.0));
        assert_eq!(body_frame(&t, Some("imu")).unwrap().0, "body");
        // Without the Imu, the lowest moving frame.
        assert_eq!(body_frame(&t, None).unwrap().0, "arm");
        t.add_dynamic(&tf("odom", "spacecraft_base", 2.0, 0.0), 10);
        assert_eq!(body_frame(&t, None).unwrap().0, "spacecraft_base");
        assert!(body_frame(&TfTree::default(), None).unwrap_err().is_empty());
    }
}
