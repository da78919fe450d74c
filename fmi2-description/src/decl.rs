//! The declaration macros.

/// Declares an enumeration that an FMU exposes as an FMI Integer: the
/// declared values are the Integer's min/max and the only values accepted.
/// `ENUMERATION` (of [`FmiEnum`](crate::FmiEnum)) lists the items with their
/// doc comments (FMI 3.0's `<EnumerationType>`); an item may carry doc
/// comments only, no other attributes.
///
/// ```
/// fmi2_description::fmi_enum! {
///     /// Integration method.
///     pub enum Solver {
///         /// Fixed step.
///         Fixed = 0,
///         /// Adaptive.
///         Adaptive = 1,
///     }
/// }
/// use fmi2_description::FmiEnum;
/// assert_eq!((Solver::MIN, Solver::MAX), (0, 1));
/// assert_eq!(Solver::from_i32(1), Some(Solver::Adaptive));
/// assert_eq!(Solver::from_i32(2), None);
/// ```
#[macro_export]
macro_rules! fmi_enum {
    (
        $(#[$m:meta])*
        $vis:vis enum $E:ident {
            $( $(#[doc = $vd:literal])* $V:ident = $d:literal ),+ $(,)?
        }
    ) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash,
                 $crate::serde::Serialize, $crate::serde::Deserialize)]
        #[serde(crate = "fmi2_description::serde")]
        #[repr(i32)]
        $vis enum $E {
            $( $(#[doc = $vd])* $V = $d ),+
        }

        impl $crate::FmiEnum for $E {
            const MIN: i32 = {
                let mut m = i32::MAX;
                $( if $d < m { m = $d; } )+
                m
            };
            const MAX: i32 = {
                let mut m = i32::MIN;
                $( if $d > m { m = $d; } )+
                m
            };
            const ENUMERATION: &'static $crate::Enumeration = &$crate::Enumeration {
                name: stringify!($E),
                items: &[ $( $crate::EnumerationItem {
                    name: stringify!($V),
                    value: $d,
                    description: concat!($($vd),*),
                }, )+ ],
            };
            #[inline]
            fn from_i32(v: i32) -> Option<Self> {
                match v {
                    $( $d => Some($E::$V), )+
                    _ => None,
                }
            }
        }

        impl $crate::FmiType for $E {
            const BASE: $crate::BaseType = $crate::BaseType::Integer;
            #[inline]
            fn to_value(self) -> $crate::Value {
                $crate::Value::Integer(self as i32)
            }
            #[inline]
            fn from_value(v: $crate::Value) -> Option<Self> {
                v.as_integer().and_then(<Self as $crate::FmiEnum>::from_i32)
            }
            #[inline]
            fn bits(self) -> u64 {
                self as i32 as u32 as u64
            }
            #[inline]
            fn integer(self) -> Option<i32> {
                Some(self as i32)
            }
        }
    };
}

/// Declares the variables of an FMU, once. Syntax, one block per group of
/// variables (a group becomes one Rust struct):
///
/// ```text
/// declare_variables! {
///     /// Doc of the struct.
///     group: pub struct Name(causality, variability, initial) {
///         field: type [= start] => "fmiName" @ VR_CONST = value_reference,
///             "description"[, unit "unit"][, min -1.0][, max 1.0]
///             [, derivative_of STATE_VR][, depends [VR, ...]];
///         ...
///     }
///     ...
/// }
/// ```
///
/// `derivative_of X` makes the row the time derivative of the Real `X` (a
/// continuous state of Model Exchange); `depends [..]` lists what the row is
/// computed from (inputs, states, parameters; for a state with `initial =
/// calculated`, what its start is computed from): `<ModelStructure>`'s
/// `dependencies` are generated from these (see `xml`).
///
/// Value references must be unique across base types (FMI allows a Real and
/// an Integer to share one; these tables do not, so that a lookup is one
/// switch): a duplicate fails to compile.
///
/// A group written `Name = NameOf<f64>` has Real rows only and is generic
/// over the scalar: `NameOf<T>` (e.g. `f64` or a dual number) with the
/// positional views `from_array`/`to_array` (declaration order), `map` and
/// `splat`, and `Name` is `NameOf<f64>`. Every group has `LEN`, `VRS` (its
/// value references) and `NAMES` (its FMI names), in declaration order: the
/// state vector, the derivatives and the outputs of a model are these
/// views, so adding a row adds it everywhere.
///
/// `type` is `f64` (Real), `i32` (Integer), `bool` (Boolean) or an
/// enumeration declared with [`fmi_enum!`] (Integer, min/max from its
/// values). `causality` is one of `parameter`, `calculated_parameter`,
/// `input`, `output`, `local`; `variability` one of `constant`, `fixed`,
/// `tunable`, `discrete`, `continuous`; `initial` one of `exact`, `approx`,
/// `calculated`, `default` (no attribute: the FMI default; inputs). Rows without a start value
/// default to the type's `Default` in the Rust struct and have no start in
/// the XML (outputs with `initial = calculated`).
///
/// Generated, in the invoking module: `mod vr` (the value references),
/// `mod var` (one `Variable` per row), `VARIABLES` (declaration order),
/// `lookup(base, vr)`, `by_name(name)`, the structs with `Default`,
/// `Serialize`/`Deserialize`, `bits_eq` and `check`, and the views `Vars` and
/// `VarsMut` with `get`/`set` by value reference. The invoking crate must
/// depend on `fmi2_description` under that name (for the serde derives).
///
/// ```
/// fmi2_description::declare_variables! {
///     inputs: pub struct Inputs(input, continuous, default) {
///         u: f64 = 0.0 => "u" @ U = 0, "The input", unit "m", min -1.0, max 1.0;
///     }
///     params: pub struct Params(parameter, fixed, exact) {
///         k: f64 = 2.0 => "k" @ K = 100, "A gain", min 0.0, max 10.0;
///         n: i32 = 3 => "n" @ N = 200, "A count", min 1, max 9;
///         on: bool = true => "on" @ ON = 300, "A switch";
///     }
/// }
/// use fmi2_description::{BaseType, Value};
/// assert_eq!(VARIABLES.len(), 4);
/// assert_eq!(lookup(BaseType::Real, vr::K).unwrap().name, "k");
/// assert!(lookup(BaseType::Integer, vr::K).is_none());
/// let (mut i, mut p) = (Inputs::default(), Params::default());
/// assert_eq!(Vars { inputs: &i, params: &p }.get(BaseType::Integer, vr::N), Some(Value::Integer(3)));
/// assert_eq!(VarsMut { inputs: &mut i, params: &mut p }.set(BaseType::Real, vr::K, Value::Real(4.0)), Ok(true));
/// assert_eq!(p.k, 4.0);
/// assert!(p.check().is_ok());
/// p.k = 11.0;
/// assert!(p.check().unwrap_err().contains("outside its declared range [0.0, 10.0]"));
/// assert_eq!((Params::LEN, Params::VRS, Params::NAMES), (3, [100, 200, 300], ["k", "n", "on"]));
/// ```
///
/// A group of Reals generic over the scalar:
///
/// ```
/// fmi2_description::declare_variables! {
///     outs: pub struct Outs = OutsOf<f64>(output, continuous, calculated) {
///         y: f64 => "y" @ Y = 10, "An output";
///         z: f64 => "z" @ Z = 11, "Another";
///     }
/// }
/// assert_eq!((Outs::LEN, Outs::VRS, Outs::NAMES), (2, [10, 11], ["y", "z"]));
/// let o: OutsOf<i64> = OutsOf::from_array([3, 4]);
/// assert_eq!((o.y, o.z, o.to_array()), (3, 4, [3, 4]));
/// let o: Outs = o.map(|x| x as f64 * 0.5);
/// assert_eq!(o, Outs { y: 1.5, z: 2.0 });
/// assert!(Outs::splat(f64::NAN).to_array().iter().all(|x| x.is_nan()));
/// ```
#[macro_export]
macro_rules! declare_variables {
    (
        $(
            $(#[$gm:meta])*
            $group:ident : $gvis:vis struct $S:ident $(= $G:ident < f64 >)? ( $causality:ident, $variability:ident, $initial:ident ) {
                $(
                    $field:ident : $ty:ident $(= $start:expr)? => $name:literal @ $VR:ident = $vr:literal,
                        $desc:literal $(, unit $unit:literal)? $(, min $min:literal)? $(, max $max:literal)?
                        $(, derivative_of $der:ident)? $(, depends [$($dep:ident),* $(,)?])? ;
                )*
            }
        )*
    ) => {
        /// Value references, one constant per declared variable.
        pub mod vr {
            $( $( pub const $VR: u32 = $vr; )* )*
        }

        /// One [`Variable`]($crate::Variable) per declared variable.
        pub mod var {
            #[allow(unused_imports)]
            use super::*;
            $( $(
                pub const $VR: $crate::Variable = $crate::Variable {
                    name: $name,
                    value_reference: $vr,
                    description: $desc,
                    causality: $crate::declare_variables!(@causality $causality),
                    variability: $crate::declare_variables!(@variability $variability),
                    initial: $crate::declare_variables!(@initial $initial),
                    kind: $crate::declare_variables!(@kind $ty [$($start)?] [$($unit)?] [$($min)?] [$($max)?]),
                    derivative_of: $crate::declare_variables!(@opt $(vr::$der)?),
                    depends: $crate::declare_variables!(@deps $([$(vr::$dep),*])?),
                    enumeration: $crate::declare_variables!(@enumeration $ty),
                };
            )* )*
        }

        /// Every declared variable, in declaration order (the order of
        /// `ModelVariables` in modelDescription.xml).
        pub const VARIABLES: &[$crate::Variable] = &[ $( $( var::$VR, )* )* ];

        /// The variable of a base type and value reference.
        #[allow(dead_code)]
        #[inline]
        pub fn lookup(base: $crate::BaseType, value_reference: u32) -> Option<&'static $crate::Variable> {
            // One switch on the value reference (jump tables over the dense
            // ranges), then the base type. Value references are unique across
            // base types in a declaration (a duplicate does not compile).
            #[deny(unreachable_patterns)]
            let v: Option<&'static $crate::Variable> = match value_reference {
                $( $( vr::$VR => Some(&var::$VR), )* )*
                _ => None,
            };
            v.filter(|v| v.kind.base_type() == base)
        }

        /// The variable of a name.
        #[allow(dead_code)]
        pub fn by_name(name: &str) -> Option<&'static $crate::Variable> {
            VARIABLES.iter().find(|v| v.name == name)
        }

        $(
            $crate::declare_variables!(@group [$(#[$gm])*] $gvis $S [$($G)?] {
                $( $field : $ty [$($start)?] => $name @ $VR, $desc; )*
            });
        )*

        /// A read view of every group: get by base type and value reference.
        #[derive(Clone, Copy)]
        pub struct Vars<'a> {
            $( pub $group: &'a $S, )*
        }

        #[allow(dead_code)]
        impl Vars<'_> {
            #[inline]
            pub fn get(&self, base: $crate::BaseType, value_reference: u32) -> Option<$crate::Value> {
                let (b, v) = match value_reference {
                    $( $(
                        vr::$VR => (
                            $crate::declare_variables!(@base $ty),
                            $crate::FmiType::to_value(self.$group.$field),
                        ),
                    )* )*
                    _ => return None,
                };
                (b == base).then_some(v)
            }

            /// A Real by value reference (`None`: no Real has it).
            #[inline]
            pub fn get_real(&self, value_reference: u32) -> Option<f64> {
                match value_reference {
                    $( $( vr::$VR => $crate::FmiType::real(self.$group.$field), )* )*
                    _ => None,
                }
            }

            /// An Integer by value reference (enumerations included).
            #[inline]
            pub fn get_integer(&self, value_reference: u32) -> Option<i32> {
                match value_reference {
                    $( $( vr::$VR => $crate::FmiType::integer(self.$group.$field), )* )*
                    _ => None,
                }
            }

            /// A Boolean by value reference.
            #[inline]
            pub fn get_boolean(&self, value_reference: u32) -> Option<bool> {
                match value_reference {
                    $( $( vr::$VR => $crate::FmiType::boolean(self.$group.$field), )* )*
                    _ => None,
                }
            }
        }

        /// A write view of every group: set by base type and value
        /// reference. The value is not range-checked here (see
        /// [`check_set`]($crate::check_set)).
        pub struct VarsMut<'a> {
            $( pub $group: &'a mut $S, )*
        }

        #[allow(dead_code)]
        impl VarsMut<'_> {
            /// `Ok(true)`: set; `Ok(false)`: no such variable; `Err`: a value
            /// of the wrong type or an undeclared enumeration value.
            #[inline]
            pub fn set(
                &mut self,
                base: $crate::BaseType,
                value_reference: u32,
                value: $crate::Value,
            ) -> Result<bool, String> {
                match value_reference {
                    $( $(
                        vr::$VR => {
                            if base != $crate::declare_variables!(@base $ty) {
                                return Ok(false);
                            }
                            self.$group.$field = $crate::FmiType::from_value(value).ok_or_else(|| {
                                format!("{} = {:?} is not one of its declared values", $name, value)
                            })?;
                            Ok(true)
                        }
                    )* )*
                    _ => Ok(false),
                }
            }
        }
    };

    // A group's struct: plain (fields of their declared types) ...
    (@group [$(#[$gm:meta])*] $gvis:vis $S:ident [] {
        $( $field:ident : $ty:ident [$($start:expr)?] => $name:literal @ $VR:ident, $desc:literal; )*
    }) => {
        $(#[$gm])*
        #[derive(Debug, Clone, Copy, PartialEq,
                 $crate::serde::Serialize, $crate::serde::Deserialize)]
        #[serde(crate = "fmi2_description::serde")]
        $gvis struct $S {
            $(
                #[doc = $desc]
                pub $field: $ty,
            )*
        }
        $crate::declare_variables!(@common $S { $( $field : $ty [$($start)?] => $name @ $VR; )* });
    };
    // ... or `Name = NameOf<f64>`: every field a Real, the struct generic over
    // the scalar (`NameOf<T>`, e.g. dual numbers), `Name` its `f64` form, with
    // the positional views `from_array`, `to_array`, `map`, `splat`.
    (@group [$(#[$gm:meta])*] $gvis:vis $S:ident [$G:ident] {
        $( $field:ident : $ty:ident [$($start:expr)?] => $name:literal @ $VR:ident, $desc:literal; )*
    }) => {
        $(#[$gm])*
        ///
        /// Generic over the scalar: the `f64` form is
        #[doc = concat!("[`", stringify!($S), "`]; the fields in declaration order are its positional view")]
        #[doc = concat!("(`", stringify!($S), "::LEN`, `VRS`, `NAMES`, `from_array`, `to_array`).")]
        #[derive(Debug, Clone, Copy, PartialEq,
                 $crate::serde::Serialize, $crate::serde::Deserialize)]
        #[serde(crate = "fmi2_description::serde")]
        $gvis struct $G<T> {
            $(
                #[doc = $desc]
                pub $field: T,
            )*
        }

        $(#[$gm])*
        $gvis type $S = $G<f64>;

        // Every row of such a group is a Real.
        const _: fn() = || {
            $( let _: [f64; 0] = [] as [$ty; 0]; )*
        };

        #[allow(dead_code)]
        impl<T: Copy> $G<T> {
            /// From the values in declaration order.
            #[inline(always)]
            pub fn from_array(a: [T; <$S>::LEN]) -> Self {
                let [$($field),*] = a;
                $G { $($field),* }
            }

            /// The values in declaration order.
            #[inline(always)]
            pub fn to_array(&self) -> [T; <$S>::LEN] {
                [$(self.$field),*]
            }

            /// Every value through `f`.
            #[inline(always)]
            pub fn map<U>(self, mut f: impl FnMut(T) -> U) -> $G<U> {
                $G { $($field: f(self.$field)),* }
            }

            /// Every value `x`.
            #[inline(always)]
            pub fn splat(x: T) -> Self {
                $G { $($field: x),* }
            }
        }
        $crate::declare_variables!(@common $S { $( $field : $ty [$($start)?] => $name @ $VR; )* });
    };
    (@common $S:ident { $( $field:ident : $ty:ident [$($start:expr)?] => $name:literal @ $VR:ident; )* }) => {
        impl Default for $S {
            /// The declared start values.
            fn default() -> Self {
                $S {
                    $( $field: $crate::declare_variables!(@start $ty $($start)?), )*
                }
            }
        }

        #[allow(dead_code)]
        impl $S {
            /// The number of variables of the group.
            pub const LEN: usize = [$(stringify!($field)),*].len();
            /// Their value references, in declaration order.
            pub const VRS: [u32; Self::LEN] = [$(vr::$VR),*];
            /// Their FMI names, in declaration order.
            pub const NAMES: [&'static str; Self::LEN] = [$($name),*];

            /// Bitwise equality of every field (exact cache keys: NaN
            /// equals NaN, -0.0 differs from 0.0).
            #[inline]
            pub fn bits_eq(&self, other: &Self) -> bool {
                (0u64 $( | ($crate::FmiType::bits(self.$field) ^ $crate::FmiType::bits(other.$field)) )*) == 0
            }

            /// Every value against its declaration ([`check_value`]($crate::check_value)).
            pub fn check(&self) -> Result<(), String> {
                $( $crate::check_value(&var::$VR, $crate::FmiType::to_value(self.$field))?; )*
                Ok(())
            }
        }
    };

    (@causality parameter) => { $crate::Causality::Parameter };
    (@causality calculated_parameter) => { $crate::Causality::CalculatedParameter };
    (@causality input) => { $crate::Causality::Input };
    (@causality output) => { $crate::Causality::Output };
    (@causality local) => { $crate::Causality::Local };

    (@variability constant) => { $crate::Variability::Constant };
    (@variability fixed) => { $crate::Variability::Fixed };
    (@variability tunable) => { $crate::Variability::Tunable };
    (@variability discrete) => { $crate::Variability::Discrete };
    (@variability continuous) => { $crate::Variability::Continuous };

    (@initial default) => { None };
    (@initial exact) => { Some($crate::Initial::Exact) };
    (@initial approx) => { Some($crate::Initial::Approx) };
    (@initial calculated) => { Some($crate::Initial::Calculated) };

    (@opt) => { None };
    (@opt $x:expr) => { Some($x) };

    (@deps) => { None };
    (@deps [$($d:expr),*]) => { Some(&[$($d),*]) };

    (@enumeration f64) => { None };
    (@enumeration i32) => { None };
    (@enumeration bool) => { None };
    (@enumeration $e:ident) => { Some(<$e as $crate::FmiEnum>::ENUMERATION) };

    (@base f64) => { $crate::BaseType::Real };
    (@base i32) => { $crate::BaseType::Integer };
    (@base bool) => { $crate::BaseType::Boolean };
    (@base $e:ident) => { $crate::BaseType::Integer };

    (@start $ty:ident) => { <$ty as Default>::default() };
    (@start $ty:ident $s:expr) => { $s };

    (@kind f64 [$($s:expr)?] [$($u:literal)?] [$($lo:literal)?] [$($hi:literal)?]) => {
        $crate::Kind::Real {
            start: $crate::declare_variables!(@opt $($s)?),
            min: $crate::declare_variables!(@opt $($lo)?),
            max: $crate::declare_variables!(@opt $($hi)?),
            unit: $crate::declare_variables!(@opt $($u)?),
        }
    };
    (@kind i32 [$($s:expr)?] [] [$($lo:literal)?] [$($hi:literal)?]) => {
        $crate::Kind::Integer {
            start: $crate::declare_variables!(@opt $($s)?),
            min: $crate::declare_variables!(@opt $($lo)?),
            max: $crate::declare_variables!(@opt $($hi)?),
        }
    };
    (@kind bool [$($s:expr)?] [] [] []) => {
        $crate::Kind::Boolean { start: $crate::declare_variables!(@opt $($s)?) }
    };
    (@kind $e:ident [$s:expr] [] [] []) => {
        $crate::Kind::Integer {
            start: Some($s as i32),
            min: Some(<$e as $crate::FmiEnum>::MIN),
            max: Some(<$e as $crate::FmiEnum>::MAX),
        }
    };
}
