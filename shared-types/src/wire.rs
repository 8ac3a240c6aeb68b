//! Enums carried as a `u64` in a message: one declaration gives the enum,
//! its wire values, names, [`TryFrom<u64>`] and [`Display`](core::fmt::Display).

/// A wire value that names no variant of the enum it was read as.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownValue {
    /// The enum's name (`Phase`, ...).
    pub type_name: &'static str,
    /// The value read.
    pub value: u64,
}

impl core::fmt::Display for UnknownValue {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{} is not a {} value", self.value, self.type_name)
    }
}

impl core::error::Error for UnknownValue {}

/// Declares an enum carried as a `u64` in a message, each variant with its
/// wire value and its name:
///
/// ```
/// uam_msgs::wire_enum! {
///     /// Doors.
///     #[derive(Default)]
///     pub enum Door {
///         /// Closed.
///         #[default]
///         Closed = 0 => "closed",
///         /// Open.
///         Open = 1 => "open",
///     }
/// }
/// assert_eq!(Door::try_from(1), Ok(Door::Open));
/// assert!(Door::try_from(7).is_err());
/// assert_eq!(Door::Open.to_string(), "open");
/// assert_eq!(Door::ALL, [Door::Closed, Door::Open]);
/// assert_eq!(u64::from(Door::Open), 1);
/// ```
///
/// It gives `#[repr(u64)]`, `Debug`, `Clone`, `Copy`, `PartialEq`, `Eq`,
/// `Hash`; `ALL` (declaration order), `name()`, `TryFrom<u64>` (an
/// [`UnknownValue`] for a value that names no variant), `From<Self> for
/// u64` and `Display` (the name). Attributes before `enum` and before each
/// variant are kept (docs, `#[derive(Default)]` with `#[default]`).
#[macro_export]
macro_rules! wire_enum {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident {
            $(
                $(#[$vmeta:meta])*
                $variant:ident = $value:literal => $text:literal
            ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[repr(u64)]
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        $vis enum $name {
            $(
                $(#[$vmeta])*
                $variant = $value,
            )+
        }

        impl $name {
            /// Every value, in declaration order.
            pub const ALL: [$name; [$($text),+].len()] = [$($name::$variant),+];

            /// The name of the value, as logs and tools show it.
            pub const fn name(self) -> &'static str {
                match self {
                    $($name::$variant => $text,)+
                }
            }
        }

        impl ::core::convert::TryFrom<u64> for $name {
            type Error = $crate::UnknownValue;

            fn try_from(value: u64) -> ::core::result::Result<Self, $crate::UnknownValue> {
                match value {
                    $($value => Ok($name::$variant),)+
                    _ => Err($crate::UnknownValue {
                        type_name: stringify!($name),
                        value,
                    }),
                }
            }
        }

        impl ::core::convert::From<$name> for u64 {
            fn from(v: $name) -> u64 {
                v as u64
            }
        }

        impl ::core::fmt::Display for $name {
            fn fmt(&self, f: &mut ::core::fmt::Formatter<'_>) -> ::core::fmt::Result {
                f.write_str(self.name())
            }
        }
    };
}
