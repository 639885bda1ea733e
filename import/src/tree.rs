//! The kinematic tree of an OpenSim model: each joint's parent and child
//! body with the placements of the joint frames in them, ordered from the
//! ground outwards, and the choice of which bodies to keep.
//!
//! Guarantee: every body is reached from the ground by exactly one joint,
//! or there is an error at the joint or body that breaks it.

use crate::frames::{Located, resolve};
use crate::osim::{Joint, OsimModel};
use hilc_lang::Diagnostic;
use hilc_lang::diag::codes;
use std::collections::{HashMap, HashSet};

/// A joint with its resolved frames.
#[derive(Clone, Debug)]
pub struct TreeJoint<'m> {
    pub joint: &'m Joint,
    pub parent: Located,
    pub child: Located,
    /// Written from OpenSim's child to its parent (`--root`): `parent` is
    /// then the OpenSim child frame and the motions are inverted.
    pub reversed: bool,
}

/// The joints ordered from the ground outwards (a parent's joint before
/// its children's, depth first), or the errors that make the model no tree.
pub fn tree(model: &OsimModel) -> Result<Vec<TreeJoint<'_>>, Vec<Diagnostic>> {
    let mut errors = Vec::new();
    let mut resolved = Vec::new();
    for j in &model.joints {
        let at = |path: &str, what: &str| {
            resolve(model, path, Some(&j.name))
                .map_err(|why| format!("the {what} frame `{path}` of joint `{}`: {why}", j.name))
        };
        match (at(&j.parent_frame, "parent"), at(&j.child_frame, "child")) {
            (Ok(parent), Ok(child)) => {
                if child.body == "ground" || parent.body == child.body {
                    errors.push(
                        Diagnostic::error(
                            codes::OSIM_UNSUPPORTED,
                            j.span,
                            format!(
                                "joint `{}` moves `{}` relative to `{}`: hilc imports joints whose child frame is on a body other than the parent's, away from the ground",
                                j.name, child.body, parent.body
                            ),
                        )
                        .hint("a reversed joint (child toward the ground) is not imported; reverse it in OpenSim"),
                    );
                } else {
                    resolved.push(TreeJoint {
                        joint: j,
                        parent,
                        child,
                        reversed: false,
                    });
                }
            }
            (p, c) => errors.extend(
                [p.err(), c.err()]
                    .into_iter()
                    .flatten()
                    .map(|why| Diagnostic::error(codes::OSIM_REFERENCE, j.span, why)),
            ),
        }
    }
    let mut by_child: HashMap<&str, Vec<usize>> = HashMap::new();
    for (i, t) in resolved.iter().enumerate() {
        by_child.entry(t.child.body.as_str()).or_default().push(i);
    }
    for b in &model.bodies {
        match by_child.get(b.name.as_str()).map(Vec::len).unwrap_or(0) {
            1 => {}
            0 => errors.push(Diagnostic::error(
                codes::OSIM_REFERENCE,
                b.span,
                format!("body `{}` is the child of no joint", b.name),
            )),
            n => {
                let mut d = Diagnostic::error(
                    codes::OSIM_UNSUPPORTED,
                    b.span,
                    format!(
                        "body `{}` is the child of {n} joints: a closed loop, which hilc does not import from OpenSim",
                        b.name
                    ),
                );
                for &i in &by_child[b.name.as_str()] {
                    d = d.note(resolved[i].joint.span, "a joint moving it");
                }
                errors.push(d);
            }
        }
    }
    for t in &resolved {
        if t.parent.body != "ground" && model.body(&t.parent.body).is_none() {
            errors.push(Diagnostic::error(
                codes::OSIM_REFERENCE,
                t.joint.span,
                format!(
                    "joint `{}` hangs on `{}`, which is no body",
                    t.joint.name, t.parent.body
                ),
            ));
        }
    }
    if !errors.is_empty() {
        return Err(errors);
    }
    // Depth first from the ground, children in the file's order, so that a
    // limb's joints follow one another.
    let mut order = Vec::with_capacity(resolved.len());
    let mut reached: HashSet<String> = HashSet::from(["ground".to_string()]);
    let mut stack = vec!["ground".to_string()];
    while let Some(body) = stack.pop() {
        let children: Vec<&TreeJoint> = resolved.iter().filter(|t| t.parent.body == body).collect();
        for t in children.into_iter().rev() {
            if reached.insert(t.child.body.clone()) {
                stack.push(t.child.body.clone());
            }
        }
        if let Some(t) = resolved.iter().find(|t| t.child.body == body) {
            order.push(t.clone());
        }
    }
    for t in &resolved {
        if !reached.contains(&t.child.body) {
            errors.push(Diagnostic::error(
                codes::OSIM_UNSUPPORTED,
                t.joint.span,
                format!(
                    "body `{}` is not reached from the ground through joints",
                    t.child.body
                ),
            ));
        }
    }
    if errors.is_empty() {
        Ok(order)
    } else {
        Err(errors)
    }
}

/// Which side a `--side` keeps: OpenSim names a body, muscle or ligament of
/// one side with the suffix `_r` or `_l`.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Side {
    Right,
    Left,
}

impl Side {
    /// Whether an element named `name` belongs to this side or to none.
    pub fn keeps(self, name: &str) -> bool {
        match self {
            Side::Right => !name.ends_with("_l"),
            Side::Left => !name.ends_with("_r"),
        }
    }
}

/// The bodies kept by `--bodies` and `--side`, or why the selection is
/// unusable (a usage error: it names the option's values, not the file).
pub fn kept_bodies(
    model: &OsimModel,
    tree: &[TreeJoint],
    bodies: Option<&[String]>,
    side: Option<Side>,
) -> Result<HashSet<String>, String> {
    let mut kept: HashSet<String> = match bodies {
        Some(list) => {
            let mut kept = HashSet::new();
            for b in list {
                if model.body(b).is_none() {
                    let known: Vec<&str> = model.bodies.iter().map(|b| b.name.as_str()).collect();
                    return Err(format!(
                        "`--bodies`: the model has no body `{b}` (it has {})",
                        known.join(", ")
                    ));
                }
                kept.insert(b.clone());
            }
            kept
        }
        None => model.bodies.iter().map(|b| b.name.clone()).collect(),
    };
    if let Some(side) = side {
        kept.retain(|b| side.keeps(b));
    }
    for t in tree {
        if kept.contains(&t.child.body)
            && t.parent.body != "ground"
            && !kept.contains(&t.parent.body)
        {
            return Err(format!(
                "body `{}` is kept but `{}`, which it hangs on (joint `{}`), is not: keep it too",
                t.child.body, t.parent.body, t.joint.name
            ));
        }
    }
    if kept.is_empty() {
        return Err("the selection keeps no body".to_string());
    }
    Ok(kept)
}

/// The tree hung from `root` instead of the ground (`--root`): `root` is
/// fixed to the ground in its pose at the ground (its frame is the ground's),
/// the joints from it up to the ground's joint are reversed, and the
/// ground's joint is dropped with its coordinates. Every other joint keeps
/// its direction. `Err` says why not (a usage error).
pub fn reroot<'m>(tree: Vec<TreeJoint<'m>>, root: &str) -> Result<Vec<TreeJoint<'m>>, String> {
    let joint_of = |body: &str| tree.iter().position(|t| t.child.body == body);
    let Some(mut at) = joint_of(root) else {
        return Err(format!(
            "`--root`: the model has no body `{root}` moved by a joint"
        ));
    };
    // The joints from `root` to the ground, root's first.
    let mut path = vec![at];
    while tree[at].parent.body != "ground" {
        at = joint_of(&tree[at].parent.body)
            .ok_or("`--root`: the tree does not reach the ground")?;
        path.push(at);
    }
    let dropped = at;
    if let Some(other) = tree
        .iter()
        .enumerate()
        .find(|(i, t)| *i != dropped && t.parent.body == "ground")
    {
        return Err(format!(
            "`--root {root}`: joint `{}` also hangs `{}` on the ground, which would then be `{root}`",
            other.1.joint.name, other.1.child.body
        ));
    }
    let mut joints: Vec<TreeJoint<'m>> = Vec::with_capacity(tree.len() - 1);
    for (i, t) in tree.into_iter().enumerate() {
        if i == dropped {
            continue;
        }
        if path.contains(&i) {
            joints.push(TreeJoint {
                joint: t.joint,
                parent: t.child,
                child: t.parent,
                reversed: true,
            });
        } else {
            joints.push(t);
        }
    }
    // Depth first from the root, as `tree` orders from the ground.
    let mut order = Vec::with_capacity(joints.len());
    let mut stack = vec![root.to_string()];
    while let Some(body) = stack.pop() {
        for t in joints.iter().filter(|t| t.parent.body == body).rev() {
            stack.push(t.child.body.clone());
        }
        if let Some(t) = joints.iter().find(|t| t.child.body == body) {
            order.push(t.clone());
        }
    }
    Ok(order)
}
