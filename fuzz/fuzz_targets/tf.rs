//! The TF tree fed arbitrary edges (static and dynamic, any frames among eight, any
//! times, translations and rotations, cycles included) and lookups between any frames at
//! any time, with pruning between.
#![no_main]
use grapple_io::decode::Transform;
use grapple_io::tf::TfTree;
use libfuzzer_sys::arbitrary::{Result, Unstructured};
use libfuzzer_sys::fuzz_target;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

const FRAMES: [&str; 8] = [
    "world",
    "map",
    "odom",
    "base_link",
    "imu",
    "wrist",
    "ft",
    "x",
];

fn frame(u: &mut Unstructured) -> Result<&'static str> {
    Ok(FRAMES[usize::from(u.arbitrary::<u8>()?) % FRAMES.len()])
}

fn transform(u: &mut Unstructured) -> Result<Transform> {
    let mut f = || u.arbitrary::<f64>();
    let translation = Vector3::new(f()?, f()?, f()?);
    let q = Quaternion::new(f()?, f()?, f()?, f()?);
    // A decoder never gives a non-finite or zero quaternion (it drops the message).
    let rotation = if q.coords.iter().all(|c| c.is_finite()) && q.norm() > 1e-9 {
        UnitQuaternion::from_quaternion(q)
    } else {
        UnitQuaternion::identity()
    };
    Ok(Transform {
        stamp_ns: None,
        parent: frame(u)?.into(),
        child: frame(u)?.into(),
        translation,
        rotation,
    })
}

fn run(u: &mut Unstructured) -> Result<()> {
    let mut tree = TfTree::default();
    while !u.is_empty() {
        match u.arbitrary::<u8>()? % 4 {
            0 => tree.add_static(&transform(u)?),
            1 => {
                let t = transform(u)?;
                tree.add_dynamic(&t, u.arbitrary()?);
            }
            2 => {
                let (a, b) = (frame(u)?, frame(u)?);
                let _ = tree.lookup(a, b, u.arbitrary()?);
                let _ = (tree.root(a), tree.parent(a), tree.static_top(a));
                let _ = (
                    tree.is_dynamic(b),
                    tree.is_dynamic_edge(b),
                    tree.has_frame(b),
                );
            }
            _ => tree.prune(u.arbitrary()?),
        }
    }
    Ok(())
}

fuzz_target!(|data: &[u8]| {
    let _ = run(&mut Unstructured::new(data));
});
