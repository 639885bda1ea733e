//! Joints: parent and child, motions with their axes and amounts, and
//! shorthands.

use super::Rule;
use super::conv::Conv;
use crate::ast::*;
use pest::iterators::Pair;

impl Conv {
    pub(super) fn joint(&self, pair: Pair<Rule>) -> JointDef {
        let span = self.span(&pair);
        let mut it = pair.into_inner();
        let name = self.ident(it.next().expect("name"));
        let parent = self.ident(it.next().expect("parent"));
        let _arrow = it.next();
        let child = self.ident(it.next().expect("child"));
        let mut shorthand = None;
        let mut stmts = Vec::new();
        for p in it {
            match p.as_rule() {
                Rule::shorthand => shorthand = Some(self.shorthand(p)),
                Rule::joint_block => {
                    for s in p.into_inner() {
                        let sspan = self.span(&s);
                        match s.as_rule() {
                            Rule::placement => {
                                let mut pi = s.into_inner();
                                let side = if pi.next().expect("side").as_str() == "parent" {
                                    Side::Parent
                                } else {
                                    Side::Child
                                };
                                let at = self.expr(pi.next().expect("at"));
                                let orient = match (pi.next(), pi.next()) {
                                    (Some(seq), Some(angles)) if seq.as_rule() == Rule::ident => {
                                        Some((self.ident(seq), self.expr(angles)))
                                    }
                                    _ => None,
                                };
                                stmts.push(JointStmt::Placement(Placement {
                                    side,
                                    at,
                                    orient,
                                    span: sspan,
                                }));
                            }
                            Rule::motion_stmt => {
                                let mut mi = s.into_inner();
                                let kind = motion_kind(mi.next().expect("kind").as_str());
                                let axis = self.axis(mi.next().expect("axis"));
                                let amount = self.amount(mi.next().expect("amount"));
                                stmts.push(JointStmt::Motion(MotionStmt {
                                    kind,
                                    axis,
                                    amount,
                                    span: sspan,
                                }));
                            }
                            Rule::coord_decl => {
                                let amount =
                                    self.amount(s.into_inner().next().expect("coordinate"));
                                stmts.push(JointStmt::Coord {
                                    amount,
                                    span: sspan,
                                });
                            }
                            _ => {}
                        }
                    }
                }
                _ => {}
            }
        }
        JointDef {
            name,
            parent,
            child,
            shorthand,
            stmts,
            span,
        }
    }

    pub(super) fn amount(&self, p: Pair<Rule>) -> Amount {
        let rule = p.as_rule();
        let pair_for_use = p.clone();
        let mut it = p.into_inner();
        match rule {
            Rule::free_coord => {
                let name = self.ident(it.next().expect("name"));
                let initial = it.next().map(|e| self.expr(e));
                Amount::Free { name, initial }
            }
            Rule::measured_coord => Amount::Measured {
                name: self.ident(it.next().expect("name")),
            },
            Rule::driven_coord => {
                let name = self.ident(it.next().expect("name"));
                Amount::Driven {
                    name,
                    value: self.expr(it.next().expect("value")),
                }
            }
            Rule::fixed_amount => Amount::Fixed(self.expr(it.next().expect("value"))),
            Rule::by_amount => Amount::By(self.expr(it.next().expect("value"))),
            Rule::coord_use => match it.next() {
                Some(id) => Amount::Use(self.ident(id)),
                None => Amount::Use(self.ident(pair_for_use)),
            },
            r => unreachable!("amount rule {r:?}"),
        }
    }

    pub(super) fn axis(&self, p: Pair<Rule>) -> AxisSpec {
        let inner = p.into_inner().next().expect("axis");
        match inner.as_rule() {
            Rule::axis_name => self.axis_name(inner),
            Rule::axis_vector => {
                let span = self.span(&inner);
                let items = inner.into_inner().map(|e| self.expr(e)).collect();
                AxisSpec::Vector(Expr {
                    kind: ExprKind::List { items, unit: None },
                    span,
                })
            }
            _ => AxisSpec::Vector(self.expr(inner)),
        }
    }

    pub(super) fn axis_name(&self, p: Pair<Rule>) -> AxisSpec {
        let s = p.as_str();
        let negative = s.starts_with('-');
        let index = match s.trim_start_matches('-') {
            "x" => 0,
            "y" => 1,
            _ => 2,
        };
        AxisSpec::Named {
            index,
            negative,
            span: self.span(&p),
        }
    }

    pub(super) fn shorthand(&self, p: Pair<Rule>) -> Shorthand {
        let span = self.span(&p);
        let mut it = p.into_inner();
        let name = self.ident(it.next().expect("name"));
        let mut args = Vec::new();
        for a in it {
            if a.as_rule() != Rule::sh_arg {
                continue;
            }
            let mut ai = a.into_inner();
            let first = ai.next().expect("arg");
            match first.as_rule() {
                Rule::axis_name => args.push(ShArg::Axis(self.axis_name(first))),
                Rule::ident => {
                    let name = self.ident(first);
                    let initial = ai.next().map(|e| self.expr(e));
                    args.push(ShArg::Coord { name, initial });
                }
                _ => args.push(ShArg::Expr(self.expr(first))),
            }
        }
        Shorthand { name, args, span }
    }
}

pub(super) fn motion_kind(s: &str) -> MotionKind {
    if s == "rotate" {
        MotionKind::Rotate
    } else {
        MotionKind::Translate
    }
}
