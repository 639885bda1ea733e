//! Evaluation of constant expressions (parameters, masses, placements).
//!
//! Used by the checker to test physical validity (positive masses, possible
//! inertias, non-zero axes) at the parameter values of this run. Coordinates,
//! time, splines and queries are not constant and make evaluation fail with
//! [`EvalError::NotConstant`]; the checker only evaluates expressions it has
//! already classified as constant. Evaluation is iterative: no expression
//! depth or chain of calls can overflow the stack. A function is evaluated
//! once per list of argument values, so calls repeated with the same values
//! (`f(x) + f(x)`, nested 80 deep) cost the distinct calls, not the paths
//! through them.

use crate::model::{BinOp, Builtin, Ex, ExprId, Exprs, FnDef, FnId, Value};
use std::collections::HashMap;

#[derive(Clone, Debug, PartialEq)]
pub enum EvalError {
    NotConstant(ExprId),
}

/// Evaluates `id` given parameter values (indexed by `ParamId`) and the
/// functions it may call.
///
/// The walk is iterative (an explicit stack per function call, and a stack
/// of calls), so arbitrarily deep expressions and long call chains cannot
/// exhaust the thread's stack; shared operands are evaluated once per call,
/// and a call once per function and argument values.
pub fn eval(
    exprs: &Exprs,
    fns: &[FnDef],
    params: &[Value],
    id: ExprId,
) -> Result<Value, EvalError> {
    Evaluator { exprs, fns, params }.run(id)
}

struct Evaluator<'a> {
    exprs: &'a Exprs,
    fns: &'a [FnDef],
    params: &'a [Value],
}

/// One function activation (or the root expression).
struct Frame<'a> {
    func: Option<&'a FnDef>,
    locals: Vec<Value>,
    /// Index of the `let` being evaluated; `lets.len()`: the body.
    next: usize,
    root: ExprId,
    memo: HashMap<u32, Value>,
    /// Nodes to visit; `true` once their operands are queued.
    stack: Vec<(ExprId, bool)>,
    /// The call node in the caller that waits for this frame's result.
    call: Option<ExprId>,
    /// The function and argument values this frame evaluates (the key of
    /// its result among the calls already evaluated).
    key: Option<CallKey>,
}

/// A function and the bits of its argument values.
type CallKey = (u32, Vec<u64>);

fn call_key(f: FnId, args: &[Value]) -> CallKey {
    let mut bits = Vec::new();
    for a in args {
        match a {
            Value::Scalar(x) => bits.extend([0, x.to_bits()]),
            Value::Vec3(v) => {
                bits.push(1);
                bits.extend(v.iter().map(|x| x.to_bits()));
            }
            Value::Mat3(m) => {
                bits.push(2);
                bits.extend(m.iter().map(|x| x.to_bits()));
            }
            Value::Bool(b) => bits.extend([3, u64::from(*b)]),
        }
    }
    (f.0, bits)
}

impl<'a> Frame<'a> {
    fn new(
        func: Option<&'a FnDef>,
        locals: Vec<Value>,
        root: ExprId,
        call: Option<ExprId>,
        key: Option<CallKey>,
    ) -> Frame<'a> {
        let next = 0;
        let root = match func {
            Some(f) => f.lets.first().copied().unwrap_or(f.body),
            None => root,
        };
        Frame {
            func,
            locals,
            next,
            root,
            memo: HashMap::new(),
            stack: vec![(root, false)],
            call,
            key,
        }
    }
}

/// Deepest chain of nested calls evaluated; the checker rejects recursion,
/// so only a malformed model can reach it.
const MAX_CALLS: usize = 100_000;

fn vec_of(v: Value) -> [f64; 3] {
    match v {
        Value::Vec3(v) => v,
        _ => [f64::NAN; 3],
    }
}

fn mat_of(v: Value) -> [f64; 9] {
    match v {
        Value::Mat3(m) => m,
        _ => [f64::NAN; 9],
    }
}

pub fn mat_mul(a: &[f64; 9], b: &[f64; 9]) -> [f64; 9] {
    let mut r = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            r[3 * i + j] = (0..3).map(|k| a[3 * i + k] * b[3 * k + j]).sum();
        }
    }
    r
}

pub fn mat_vec(a: &[f64; 9], v: &[f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| (0..3).map(|k| a[3 * i + k] * v[k]).sum())
}

/// Rotation by `angle` about the unit vector `axis` (Rodrigues).
pub fn axis_angle(axis: [f64; 3], angle: f64) -> [f64; 9] {
    let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    let [x, y, z] = axis.map(|a| a / n);
    let (s, c) = angle.sin_cos();
    let t = 1.0 - c;
    [
        t * x * x + c,
        t * x * y - s * z,
        t * x * z + s * y,
        t * x * y + s * z,
        t * y * y + c,
        t * y * z - s * x,
        t * x * z - s * y,
        t * y * z + s * x,
        t * z * z + c,
    ]
}

impl<'a> Evaluator<'a> {
    fn node(&self, id: ExprId) -> Result<&'a Ex, EvalError> {
        if id.index() < self.exprs.len() {
            Ok(self.exprs.get(id))
        } else {
            Err(EvalError::NotConstant(id))
        }
    }

    fn run(&self, root: ExprId) -> Result<Value, EvalError> {
        let mut frames: Vec<Frame<'a>> = vec![Frame::new(None, Vec::new(), root, None, None)];
        let mut calls: HashMap<CallKey, Value> = HashMap::new();
        loop {
            let depth = frames.len();
            let Some(f) = frames.last_mut() else {
                return Err(EvalError::NotConstant(root));
            };
            if let Some((id, expanded)) = f.stack.pop() {
                if f.memo.contains_key(&id.0) {
                    continue;
                }
                let ex = self.node(id)?;
                if !expanded {
                    f.stack.push((id, true));
                    for o in ex.operands() {
                        if !f.memo.contains_key(&o.0) {
                            f.stack.push((o, false));
                        }
                    }
                    continue;
                }
                let arg = |o: &ExprId| f.memo.get(&o.0).copied().ok_or(EvalError::NotConstant(*o));
                let v = match ex {
                    Ex::Call(fid, args) => {
                        let def = self
                            .fns
                            .get(fid.index())
                            .ok_or(EvalError::NotConstant(id))?;
                        let locals = args.iter().map(arg).collect::<Result<Vec<_>, _>>()?;
                        let key = call_key(*fid, &locals);
                        if let Some(&v) = calls.get(&key) {
                            f.memo.insert(id.0, v);
                            continue;
                        }
                        if depth >= MAX_CALLS {
                            return Err(EvalError::NotConstant(id));
                        }
                        frames.push(Frame::new(Some(def), locals, def.body, Some(id), Some(key)));
                        continue;
                    }
                    _ => self.apply(id, ex, &f.locals, &arg)?,
                };
                f.memo.insert(id.0, v);
                continue;
            }
            // The frame's current root is evaluated.
            let v = f
                .memo
                .get(&f.root.0)
                .copied()
                .ok_or(EvalError::NotConstant(f.root))?;
            match f.func {
                Some(def) if f.next < def.lets.len() => {
                    f.locals.push(v);
                    f.next += 1;
                    f.root = def.lets.get(f.next).copied().unwrap_or(def.body);
                    let r = f.root;
                    f.stack.push((r, false));
                }
                Some(_) => {
                    let call = f.call;
                    if let Some(key) = f.key.take() {
                        calls.insert(key, v);
                    }
                    frames.pop();
                    match (frames.last_mut(), call) {
                        (Some(parent), Some(c)) => {
                            parent.memo.insert(c.0, v);
                        }
                        _ => return Ok(v),
                    }
                }
                None => return Ok(v),
            }
        }
    }

    fn apply(
        &self,
        id: ExprId,
        ex: &Ex,
        locals: &[Value],
        arg: &dyn Fn(&ExprId) -> Result<Value, EvalError>,
    ) -> Result<Value, EvalError> {
        use Value::*;
        let s = |o: &ExprId| arg(o).map(|v| v.scalar());
        Ok(match ex {
            Ex::Num(x) => Scalar(*x),
            Ex::Bool(b) => Bool(*b),
            Ex::Time | Ex::Coord(_) | Ex::Spline { .. } | Ex::Query(_) => {
                return Err(EvalError::NotConstant(id));
            }
            Ex::Param(p) => self
                .params
                .get(p.index())
                .copied()
                .ok_or(EvalError::NotConstant(id))?,
            Ex::Local(i) => locals
                .get(*i as usize)
                .copied()
                .ok_or(EvalError::NotConstant(id))?,
            Ex::Vec3(c) => Vec3([s(&c[0])?, s(&c[1])?, s(&c[2])?]),
            Ex::Mat3(c) => {
                let mut m = [0.0; 9];
                for k in 0..9 {
                    m[k] = s(&c[k])?;
                }
                Mat3(m)
            }
            Ex::Neg(a) => match arg(a)? {
                Scalar(x) => Scalar(-x),
                Vec3(v) => Vec3(v.map(|x| -x)),
                Mat3(m) => Mat3(m.map(|x| -x)),
                Bool(b) => Bool(!b),
            },
            Ex::Not(a) => Bool(!matches!(arg(a)?, Bool(true))),
            Ex::PowI(a, n) => Scalar(s(a)?.powi(*n)),
            Ex::Bin(op, a, b) => binary(*op, arg(a)?, arg(b)?),
            Ex::Component(a, k) => Scalar(
                vec_of(arg(a)?)
                    .get(*k as usize)
                    .copied()
                    .unwrap_or(f64::NAN),
            ),
            Ex::If(c, a, b) => {
                if matches!(arg(c)?, Bool(true)) {
                    arg(a)?
                } else {
                    arg(b)?
                }
            }
            Ex::Builtin(b, args) => {
                let v = args.iter().map(arg).collect::<Result<Vec<_>, _>>()?;
                builtin(*b, &v)
            }
            Ex::Call(..) => return Err(EvalError::NotConstant(id)),
        })
    }
}

fn binary(op: BinOp, x: Value, y: Value) -> Value {
    use Value::*;
    match (op, x, y) {
        (BinOp::Add, Scalar(a), Scalar(b)) => Scalar(a + b),
        (BinOp::Add, Vec3(a), Vec3(b)) => Vec3([a[0] + b[0], a[1] + b[1], a[2] + b[2]]),
        (BinOp::Add, Mat3(a), Mat3(b)) => Mat3(std::array::from_fn(|k| a[k] + b[k])),
        (BinOp::Sub, Scalar(a), Scalar(b)) => Scalar(a - b),
        (BinOp::Sub, Vec3(a), Vec3(b)) => Vec3([a[0] - b[0], a[1] - b[1], a[2] - b[2]]),
        (BinOp::Sub, Mat3(a), Mat3(b)) => Mat3(std::array::from_fn(|k| a[k] - b[k])),
        (BinOp::Mul, Scalar(a), Scalar(b)) => Scalar(a * b),
        (BinOp::Mul, Scalar(a), Vec3(v)) | (BinOp::Mul, Vec3(v), Scalar(a)) => {
            Vec3(v.map(|x| a * x))
        }
        (BinOp::Mul, Scalar(a), Mat3(m)) | (BinOp::Mul, Mat3(m), Scalar(a)) => {
            Mat3(m.map(|x| a * x))
        }
        (BinOp::Mul, Mat3(m), Vec3(v)) => Vec3(mat_vec(&m, &v)),
        (BinOp::Mul, Mat3(a), Mat3(b)) => Mat3(mat_mul(&a, &b)),
        (BinOp::Div, Scalar(a), Scalar(b)) => Scalar(a / b),
        (BinOp::Div, Vec3(v), Scalar(b)) => Vec3(v.map(|x| x / b)),
        (BinOp::Div, Mat3(m), Scalar(b)) => Mat3(m.map(|x| x / b)),
        (BinOp::Pow, Scalar(a), Scalar(b)) => Scalar(a.powf(b)),
        (BinOp::Lt, Scalar(a), Scalar(b)) => Bool(a < b),
        (BinOp::Le, Scalar(a), Scalar(b)) => Bool(a <= b),
        (BinOp::Gt, Scalar(a), Scalar(b)) => Bool(a > b),
        (BinOp::Ge, Scalar(a), Scalar(b)) => Bool(a >= b),
        (BinOp::Eq, a, b) => Bool(a == b),
        (BinOp::Ne, a, b) => Bool(a != b),
        (BinOp::And, Bool(a), Bool(b)) => Bool(a && b),
        (BinOp::Or, Bool(a), Bool(b)) => Bool(a || b),
        // The checker admits no other combination.
        _ => Scalar(f64::NAN),
    }
}

fn builtin(b: Builtin, v: &[Value]) -> Value {
    use Value::*;
    let s = |i: usize| v.get(i).map(|x| x.scalar()).unwrap_or(f64::NAN);
    let vv = |i: usize| v.get(i).map(|x| vec_of(*x)).unwrap_or([f64::NAN; 3]);
    match b {
        Builtin::Sin => Scalar(s(0).sin()),
        Builtin::Cos => Scalar(s(0).cos()),
        Builtin::Tan => Scalar(s(0).tan()),
        Builtin::Asin => Scalar(s(0).asin()),
        Builtin::Acos => Scalar(s(0).acos()),
        Builtin::Atan => Scalar(s(0).atan()),
        Builtin::Atan2 => Scalar(s(0).atan2(s(1))),
        Builtin::Sqrt => Scalar(s(0).sqrt()),
        Builtin::Exp => Scalar(s(0).exp()),
        Builtin::Log => Scalar(s(0).ln()),
        Builtin::Abs => Scalar(s(0).abs()),
        Builtin::Min => Scalar(if s(0) < s(1) { s(0) } else { s(1) }),
        Builtin::Max => Scalar(if s(0) > s(1) { s(0) } else { s(1) }),
        Builtin::Dot => {
            let (a, b) = (vv(0), vv(1));
            Scalar(a[0] * b[0] + a[1] * b[1] + a[2] * b[2])
        }
        Builtin::Cross => {
            let (a, b) = (vv(0), vv(1));
            Vec3([
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ])
        }
        Builtin::Norm => {
            let a = vv(0);
            Scalar((a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt())
        }
        Builtin::Unit => {
            let a = vv(0);
            let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            Vec3(a.map(|x| x / n))
        }
        Builtin::RotX => Mat3(axis_angle([1.0, 0.0, 0.0], s(0))),
        Builtin::RotY => Mat3(axis_angle([0.0, 1.0, 0.0], s(0))),
        Builtin::RotZ => Mat3(axis_angle([0.0, 0.0, 1.0], s(0))),
        Builtin::AxisAngle => Mat3(axis_angle(vv(0), s(1))),
        Builtin::Transpose => {
            let m = v.first().map(|x| mat_of(*x)).unwrap_or([f64::NAN; 9]);
            Mat3([m[0], m[3], m[6], m[1], m[4], m[7], m[2], m[5], m[8]])
        }
        Builtin::Diag => Mat3([s(0), 0.0, 0.0, 0.0, s(1), 0.0, 0.0, 0.0, s(2)]),
    }
}

/// Eigenvalues of a symmetric 3×3 matrix (row-major), ascending, by cyclic
/// Jacobi rotations.
pub fn symmetric_eigenvalues(m: &[f64; 9]) -> [f64; 3] {
    let mut a = [[m[0], m[1], m[2]], [m[3], m[4], m[5]], [m[6], m[7], m[8]]];
    for _ in 0..64 {
        let off = a[0][1].abs() + a[0][2].abs() + a[1][2].abs();
        if off <= 1e-300 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q] == 0.0 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for k in 0..3 {
                let akp = a[k][p];
                let akq = a[k][q];
                a[k][p] = c * akp - s * akq;
                a[k][q] = s * akp + c * akq;
            }
            for k in 0..3 {
                let apk = a[p][k];
                let aqk = a[q][k];
                a[p][k] = c * apk - s * aqk;
                a[q][k] = s * apk + c * aqk;
            }
        }
    }
    let mut e = [a[0][0], a[1][1], a[2][2]];
    e.sort_by(|x, y| x.total_cmp(y));
    e
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigenvalues_of_a_rotated_diagonal() {
        let r = axis_angle([1.0, 2.0, 3.0], 0.7);
        let d = [1.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 4.0];
        let rt = [r[0], r[3], r[6], r[1], r[4], r[7], r[2], r[5], r[8]];
        let m = mat_mul(&mat_mul(&r, &d), &rt);
        let e = symmetric_eigenvalues(&m);
        for (a, b) in e.iter().zip([1.0, 2.0, 4.0]) {
            assert!((a - b).abs() < 1e-12, "{e:?}");
        }
    }

    #[test]
    fn axis_angle_is_a_rotation() {
        let r = axis_angle([0.0, 0.0, 2.0], std::f64::consts::FRAC_PI_2);
        let v = mat_vec(&r, &[1.0, 0.0, 0.0]);
        assert!((v[0]).abs() < 1e-15 && (v[1] - 1.0).abs() < 1e-15);
    }
}
