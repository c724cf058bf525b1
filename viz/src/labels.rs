//! Where the scene's labels land on screen, so that the joints' labels can be merged
//! until none overlaps another (issue 24; docs/design.md section 7, "What the viewer
//! shows").
//!
//! Rerun 0.36 draws a 3D point's label as one line of text centred under the point's
//! projection, 5 px below it, on a background grown by 6 px left and right and 4 px up and
//! down (`re_view_spatial/src/ui.rs`, `create_labels`), and projects with a pinhole of
//! 55 degrees vertical field of view (`eye.rs`, `DEFAULT_FOV_Y`) from the eye grapple sends
//! ([`super::scene::camera`]). The Scene view is [`VIEW_PX`] at the window size the viewer
//! tests use (1600 x 1000); a larger view draws the same labels relatively smaller.

use super::scene::v3;
use nalgebra::Vector3;

/// The Scene view's size in a 1600 x 1000 viewer window with grapple's blueprint, px
/// (width, height: the left 2/5 of the window, 3/4 of the column below the tab bar).
pub const VIEW_PX: [f64; 2] = [640.0, 680.0];

/// Rerun's default vertical field of view of a 3D view, rad (55 degrees).
const FOV_Y: f64 = 55.0 * std::f64::consts::PI / 180.0;

/// Width of one character of a label in the viewer's font, px (measured: `contact force,
/// 1 m = 500 N`, 26 characters, spans 151 px in the native viewer), rounded up.
const CHAR_PX: f64 = 6.2;

/// Height of a label's line of text, px (its background, 8 px more, measured 21 to 22 px).
const LINE_PX: f64 = 14.0;

/// A label's background on screen, px from the view's top left corner.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelBox {
    /// The label's text.
    pub text: String,
    /// Left, top, right and bottom edges, px.
    pub rect: [f64; 4],
    /// The colour of its text (its entity's colour; black unless given: `with_color`).
    pub color: [u8; 3],
}

impl LabelBox {
    /// The label with its text in `color`.
    pub fn with_color(self, color: [u8; 3]) -> Self {
        Self { color, ..self }
    }

    /// Whether the two backgrounds share any pixel.
    pub fn overlaps(&self, other: &LabelBox) -> bool {
        self.within(other, 0.0)
    }

    /// Whether the two backgrounds come closer than `gap` px.
    fn within(&self, other: &LabelBox, gap: f64) -> bool {
        let (a, b) = (self.rect, other.rect);
        a[0] < b[2] + gap && b[0] < a[2] + gap && a[1] < b[3] + gap && b[1] < a[3] + gap
    }
}

/// Pixels two labels keep apart when they are merged ([`merged_labels`]): room for the
/// arm's motion after the first frame, from which the labels are placed.
const MERGE_GAP_PX: f64 = 12.0;

/// `label` with `name` appended: `joint1` and `joint2` give `joint1, 2` (the part of
/// `name` after what it shares with the label's first name, when that ends in a
/// non-digit), other names `a, b`.
fn append(label: &str, name: &str) -> String {
    let first = label.split(", ").next().unwrap_or("");
    let shared = first
        .char_indices()
        .zip(name.chars())
        .take_while(|((_, a), b)| a == b)
        .last()
        .map_or(0, |((i, c), _)| i + c.len_utf8());
    let prefix = &name[..shared];
    let stem = prefix.trim_end_matches(|c: char| c.is_ascii_digit());
    if !stem.is_empty() && stem.len() < name.len() {
        format!("{label}, {}", &name[stem.len()..])
    } else {
        format!("{label}, {name}")
    }
}

/// The Scene view's camera as the viewer applies it: eye and look target (world frame, m),
/// z up, projecting onto a view of [`VIEW_PX`].
#[derive(Debug, Clone, Copy)]
pub struct Screen {
    eye: Vector3<f64>,
    forward: Vector3<f64>,
    right: Vector3<f64>,
    up: Vector3<f64>,
    /// Focal length, px.
    focal: f64,
}

impl Screen {
    /// The view from `eye` towards `target` (world frame, m; as [`super::scene::camera`]
    /// returns them), with z up.
    pub fn new(eye: [f32; 3], target: [f32; 3]) -> Self {
        let (eye, target) = (v3(eye), v3(target));
        let forward = (target - eye).normalize();
        let right = forward.cross(&Vector3::z()).normalize();
        let up = right.cross(&forward);
        let focal = 0.5 * VIEW_PX[1] / (0.5 * FOV_Y).tan();
        Self {
            eye,
            forward,
            right,
            up,
            focal,
        }
    }

    /// Where world point `p` (m) lands, px from the view's top left; `None` behind the eye.
    pub fn project(&self, p: &Vector3<f64>) -> Option<[f64; 2]> {
        let d = p - self.eye;
        let depth = d.dot(&self.forward);
        if depth <= 0.0 {
            return None;
        }
        let x = 0.5 * VIEW_PX[0] + self.focal * d.dot(&self.right) / depth;
        let y = 0.5 * VIEW_PX[1] - self.focal * d.dot(&self.up) / depth;
        Some([x, y])
    }

    /// The world vector (m) that moves point `p` by `px` pixels to the right on screen
    /// (zero behind the eye).
    pub fn rightwards(&self, p: &Vector3<f64>, px: f64) -> Vector3<f64> {
        let depth = (p - self.eye).dot(&self.forward).max(0.0);
        self.right * (px * depth / self.focal)
    }

    /// Pixels on screen per metre straight up (world z) at point `p` (m); 0 behind the eye.
    pub fn px_per_metre_up(&self, p: &Vector3<f64>) -> f64 {
        match (self.project(p), self.project(&(p + 1e-3 * Vector3::z()))) {
            (Some(a), Some(b)) => 1e3 * (a[1] - b[1]).abs(),
            _ => 0.0,
        }
    }

    /// The background of label `text` on world point `p` (m), as the viewer draws it.
    pub fn label_box(&self, p: &Vector3<f64>, text: &str) -> Option<LabelBox> {
        let [x, y] = self.project(p)?;
        let half = 0.5 * CHAR_PX * text.chars().count() as f64;
        let top = y + 5.0;
        Some(LabelBox {
            text: text.to_string(),
            rect: [
                x - half - 6.0,
                top - 4.0,
                x + half + 6.0,
                top + LINE_PX + 4.0,
            ],
            color: [0; 3],
        })
    }
}

/// The labels of points `at` (world frame, m) named `names`, merged until no two come
/// within [`MERGE_GAP_PX`] of each other on `screen`: a point near a label joins it (its
/// name appended, `joint1, 2`), and each label sits on the first of its points where it
/// clears the `fixed` labels (the ones placed already), or on its first point when none
/// does. Returns one text per point, empty for a point labelled elsewhere.
pub fn merged_labels(
    screen: &Screen,
    at: &[Vector3<f64>],
    names: &[String],
    fixed: &[LabelBox],
) -> Vec<String> {
    let n = at.len().min(names.len());
    let mut groups: Vec<Group> = Vec::new();
    for i in 0..n {
        let single = Group::new(i, names);
        match groups.iter().position(|g| g.near(&single, screen, at)) {
            Some(j) => groups[j].join(single, names),
            None => groups.push(single),
        }
    }
    loop {
        for g in &mut groups {
            g.place(screen, at, fixed);
        }
        let pair = (1..groups.len()).find_map(|i| {
            (0..i)
                .find(|&j| groups[j].near(&groups[i], screen, at))
                .map(|j| (j, i))
        });
        let Some((j, i)) = pair else { break };
        let later = groups.remove(i);
        groups[j].join(later, names);
    }
    let mut labels = vec![String::new(); at.len()];
    for g in groups {
        labels[g.anchor] = g.text;
    }
    labels
}

/// Points sharing one label ([`merged_labels`]).
#[derive(Debug, Clone)]
struct Group {
    /// Indices of its points, in order.
    members: Vec<usize>,
    /// The point the label sits on.
    anchor: usize,
    text: String,
}

impl Group {
    fn new(i: usize, names: &[String]) -> Self {
        Self {
            members: vec![i],
            anchor: i,
            text: names[i].clone(),
        }
    }

    /// Its label's background, on its anchor.
    fn label(&self, screen: &Screen, at: &[Vector3<f64>]) -> Option<LabelBox> {
        screen.label_box(&at[self.anchor], &self.text)
    }

    /// Whether its label and `other`'s come within [`MERGE_GAP_PX`].
    fn near(&self, other: &Group, screen: &Screen, at: &[Vector3<f64>]) -> bool {
        match (self.label(screen, at), other.label(screen, at)) {
            (Some(a), Some(b)) => a.within(&b, MERGE_GAP_PX),
            _ => false,
        }
    }

    /// `other`'s points and names appended.
    fn join(&mut self, other: Group, names: &[String]) {
        for i in other.members {
            self.members.push(i);
            self.text = append(&self.text, &names[i]);
        }
    }

    /// Sits on the first of its points where its label clears every `fixed` one.
    fn place(&mut self, screen: &Screen, at: &[Vector3<f64>], fixed: &[LabelBox]) {
        let clear = |i: &usize| {
            screen
                .label_box(&at[*i], &self.text)
                .is_some_and(|b| !fixed.iter().any(|f| f.within(&b, MERGE_GAP_PX)))
        };
        self.anchor = self
            .members
            .iter()
            .copied()
            .find(clear)
            .unwrap_or(self.members[0]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_point_ahead_lands_in_the_middle_and_labels_side_by_side_do_not_overlap() {
        let s = Screen::new([0.0, -10.0, 0.0], [0.0, 0.0, 0.0]);
        let c = s.project(&Vector3::zeros()).unwrap();
        assert!(
            (c[0] - 320.0).abs() < 1e-9 && (c[1] - 340.0).abs() < 1e-9,
            "{c:?}"
        );
        // Half the view's height at 10 m is 10 tan(27.5 deg) = 5.21 m.
        let top = s.project(&Vector3::new(0.0, 0.0, 5.206)).unwrap();
        assert!(top[1].abs() < 0.5, "{top:?}");
        assert!(s.project(&Vector3::new(0.0, -11.0, 0.0)).is_none());
        // joint1 and joint2 0.1 m apart at 10 m: 6.5 px, so the two merge; 2 m apart do not.
        let names = vec!["joint1".to_string(), "joint2".to_string()];
        let near = [Vector3::zeros(), Vector3::new(0.1, 0.0, 0.0)];
        assert_eq!(merged_labels(&s, &near, &names, &[]), ["joint1, 2", ""]);
        let far = [Vector3::zeros(), Vector3::new(2.0, 0.0, 0.0)];
        assert_eq!(merged_labels(&s, &far, &names, &[]), ["joint1", "joint2"]);
        // A label over a fixed one sits on another of its points.
        let both = s
            .label_box(&Vector3::new(0.1, 0.0, 0.0), "joint1, 2")
            .unwrap();
        assert_eq!(merged_labels(&s, &near, &names, &[both]), ["joint1, 2", ""]);
        // Three joints 26 px apart merge; their label clears a fixed one on the left
        // only on the third.
        let fixed = s
            .label_box(&Vector3::new(-0.7, 0.0, 0.0), "spacecraft")
            .unwrap();
        assert_eq!(
            merged_labels(&s, &far, &names, std::slice::from_ref(&fixed)),
            ["joint1", "joint2"]
        );
        let mut row: Vec<Vector3<f64>> = (0..3)
            .map(|i| Vector3::new(0.4 * i as f64, 0.0, 0.0))
            .collect();
        row.push(Vector3::new(2.0, 0.0, 0.0));
        let four: Vec<String> = ["joint1", "joint2", "joint3", "grasp"]
            .map(String::from)
            .into();
        let placed = merged_labels(&s, &row, &four, &[fixed]);
        assert_eq!(placed, ["", "", "joint1, 2, 3", "grasp"]);
        assert_eq!(
            append("panda_joint1, 2", "panda_joint3"),
            "panda_joint1, 2, 3"
        );
        assert_eq!(append("joint7", "grasp"), "joint7, grasp");
        assert_eq!(append("wrist", "wrist_2"), "wrist, _2");
    }
}
