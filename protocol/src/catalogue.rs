//! The machinery behind the message table in `message.rs`: one `catalogue!`
//! entry per message generates its type code and name ([`MsgType`]), its variant of
//! [`Message`], its payload length, its encoder and its decoder.
//!
//! Owns the wire codec of a field ([`Field`]) and of a variable-length payload
//! ([`Custom`]). It must not hold any message: those are `message.rs`'s.
//!
//! [`MsgType`]: crate::message::MsgType
//! [`Message`]: crate::message::Message

/// Little-endian reader over a payload whose length was already checked.
pub(crate) struct Rd<'a>(pub(crate) &'a [u8]);

impl Rd<'_> {
    pub(crate) fn take<const N: usize>(&mut self) -> [u8; N] {
        // The usual case, a fixed-size load (a copy of a run-time length is a call
        // to memcpy, per field).
        if let Some((head, rest)) = self.0.split_first_chunk::<N>() {
            self.0 = rest;
            return *head;
        }
        let mut a = [0u8; N];
        // Lengths are checked before any read; an empty remainder yields zeros, never a panic.
        let n = N.min(self.0.len());
        a[..n].copy_from_slice(&self.0[..n]);
        self.0 = &self.0[n..];
        a
    }
}

/// Little-endian writer into a fixed payload buffer.
pub(crate) struct Wr<'a> {
    pub(crate) buf: &'a mut [u8; crate::frame::MAX_PAYLOAD],
    pub(crate) len: usize,
}

impl Wr<'_> {
    pub(crate) fn put(&mut self, bytes: &[u8]) {
        self.buf[self.len..self.len + bytes.len()].copy_from_slice(bytes);
        self.len += bytes.len();
    }

    /// [`Wr::put`] of a fixed-size field: a store, not a call to memcpy.
    pub(crate) fn put_array<const N: usize>(&mut self, bytes: [u8; N]) {
        self.buf[self.len..self.len + N].copy_from_slice(&bytes);
        self.len += N;
    }
}

/// A fixed-size field of a message on the wire.
pub(crate) trait Field: Sized {
    /// Bytes on the wire.
    const LEN: usize;
    /// Write it.
    fn put(&self, w: &mut Wr<'_>);
    /// Read it; `None` if the bytes are not a defined value.
    fn get(r: &mut Rd<'_>) -> Option<Self>;
}

macro_rules! le_field {
    ($($t:ty),*) => {$(
        impl Field for $t {
            const LEN: usize = core::mem::size_of::<$t>();
            fn put(&self, w: &mut Wr<'_>) {
                w.put_array(self.to_le_bytes())
            }
            fn get(r: &mut Rd<'_>) -> Option<Self> {
                Some(<$t>::from_le_bytes(r.take()))
            }
        }
    )*};
}
le_field!(u8, u16, i16, u32, i32, u64, i64);

impl<const N: usize> Field for [u8; N] {
    const LEN: usize = N;
    fn put(&self, w: &mut Wr<'_>) {
        w.put(self)
    }
    fn get(r: &mut Rd<'_>) -> Option<Self> {
        Some(r.take())
    }
}

/// A payload whose length depends on its content (SAMPLES).
pub(crate) trait Custom: Sized {
    /// The length the payload must have, from its first bytes.
    fn len(payload: &[u8]) -> usize;
    /// The length of its payload as `put` writes it.
    fn encoded_len(&self) -> usize;
    /// Write it.
    fn put(&self, w: &mut Wr<'_>);
    /// Read it; `Err(field)` names the field that holds an undefined value.
    fn get(r: &mut Rd<'_>) -> Result<Self, &'static str>;
}

/// The message table: `Name = code, "WIRE_NAME"` then nothing (no payload),
/// `{ field: Type, … }` (fixed fields, in wire order) or `(Type)` (a [`Custom`]
/// payload), each ended by `;` and preceded by its docs.
macro_rules! catalogue {
    // Munch one entry at a time into the enum's variants and a uniform item list.
    (@munch [$($enum:tt)*] [$($items:tt)*]) => {
        catalogue!(@emit [$($enum)*] [$($items)*]);
    };
    (@munch [$($enum:tt)*] [$($items:tt)*]
        $(#[$m:meta])* $name:ident = $code:literal, $wire:literal; $($rest:tt)*) => {
        catalogue!(@munch [$($enum)* $(#[$m])* $name,]
            [$($items)* { unit $name $code $wire {} () }] $($rest)*);
    };
    (@munch [$($enum:tt)*] [$($items:tt)*]
        $(#[$m:meta])* $name:ident = $code:literal, $wire:literal
        { $($(#[$fm:meta])* $f:ident : $t:ty),* $(,)? }; $($rest:tt)*) => {
        catalogue!(@munch [$($enum)* $(#[$m])* $name { $($(#[$fm])* $f: $t),* },]
            [$($items)* { fields $name $code $wire { $($f: $t),* } () }] $($rest)*);
    };
    (@munch [$($enum:tt)*] [$($items:tt)*]
        $(#[$m:meta])* $name:ident = $code:literal, $wire:literal ($ct:ty); $($rest:tt)*) => {
        catalogue!(@munch [$($enum)* $(#[$m])* $name($ct),]
            [$($items)* { custom $name $code $wire {} ($ct) }] $($rest)*);
    };

    // Patterns, bindings, lengths, writers and readers for each shape.
    (@pat unit $name:ident) => { Message::$name };
    (@pat fields $name:ident) => { Message::$name { .. } };
    (@pat custom $name:ident) => { Message::$name(_) };
    (@bind unit $name:ident $v:ident {$($f:ident),*}) => { Message::$name };
    (@bind fields $name:ident $v:ident {$($f:ident),*}) => { Message::$name { $($f),* } };
    (@bind custom $name:ident $v:ident {$($f:ident),*}) => { Message::$name($v) };
    (@len unit $p:ident () {$($t:ty),*}) => { 0 };
    (@len fields $p:ident () {$($t:ty),*}) => { 0 $(+ <$t as Field>::LEN)* };
    (@len custom $p:ident ($ct:ty) {$($t:ty),*}) => { <$ct as Custom>::len($p) };
    (@sized unit $name:ident $v:ident) => { Message::$name };
    (@sized fields $name:ident $v:ident) => { Message::$name { .. } };
    (@sized custom $name:ident $v:ident) => { Message::$name($v) };
    (@size unit $v:ident () {$($t:ty),*}) => { 0 };
    (@size fields $v:ident () {$($t:ty),*}) => { 0 $(+ <$t as Field>::LEN)* };
    (@size custom $v:ident ($ct:ty) {$($t:ty),*}) => { Custom::encoded_len($v) };
    (@put $w:ident $v:ident unit {$($f:ident),*}) => { {} };
    (@put $w:ident $v:ident fields {$($f:ident),*}) => { { $(Field::put($f, &mut $w);)* } };
    (@put $w:ident $v:ident custom {$($f:ident),*}) => { Custom::put($v, &mut $w) };
    (@get $r:ident $err:ident unit $name:ident {$($f:ident: $t:ty),*} ()) => { Message::$name };
    (@get $r:ident $err:ident fields $name:ident {$($f:ident: $t:ty),*} ()) => {
        Message::$name { $($f: <$t as Field>::get(&mut $r).ok_or($err(stringify!($f)))?),* }
    };
    (@get $r:ident $err:ident custom $name:ident {$($f:ident: $t:ty),*} ($ct:ty)) => {
        Message::$name(<$ct as Custom>::get(&mut $r).map_err($err)?)
    };

    (@emit [$($enum:tt)*]
        [$({ $shape:ident $name:ident $code:literal $wire:literal
             { $($f:ident: $t:ty),* } ($($ct:ty)?) })*]) => {
        /// The message types of the catalogue, with their codes.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
        #[repr(u8)]
        #[allow(missing_docs)]
        pub enum MsgType {
            $($name = $code,)*
        }

        impl MsgType {
            /// Every message type, in catalogue order.
            pub const ALL: &'static [MsgType] = &[$(MsgType::$name),*];

            /// The catalogue name, as in `docs/protocol.md`.
            pub fn name(self) -> &'static str {
                match self {
                    $(MsgType::$name => $wire,)*
                }
            }
        }

        /// Every message of the catalogue, with its fields.
        ///
        /// `Samples` makes the enum ~250 bytes: boxing it would need an allocator,
        /// which this `no_std` crate does without; a message is built, sent and dropped.
        ///
        /// With the `serde` feature a message serialises as `{"type": "STATUS_REPLY",
        /// "fields": {…}}`: the catalogue's name, and each field by its name in
        /// `docs/protocol.md` (units in the names: `uptime_us`, `gyro_pulses`).
        #[derive(Debug, Clone, PartialEq, Eq)]
        #[cfg_attr(feature = "serde", derive(serde::Serialize))]
        #[cfg_attr(feature = "serde", serde(tag = "type", content = "fields", rename_all = "SCREAMING_SNAKE_CASE"))]
        #[allow(missing_docs, clippy::large_enum_variant)]
        pub enum Message {
            $($enum)*
        }

        impl Message {
            /// The message's type code.
            pub fn msg_type(&self) -> MsgType {
                match self {
                    $(catalogue!(@pat $shape $name) => MsgType::$name,)*
                }
            }

            /// Write the payload into `buf`; returns its length (always ≤ [`MAX_PAYLOAD`]).
            pub fn encode_payload(&self, buf: &mut [u8; MAX_PAYLOAD]) -> usize {
                let mut w = Wr { buf, len: 0 };
                match self {
                    $(catalogue!(@bind $shape $name v {$($f),*}) => catalogue!(@put w v $shape {$($f),*}),)*
                }
                w.len
            }

            /// The payload's length as [`Message::encode_payload`] writes it, without
            /// writing it.
            pub fn payload_len(&self) -> usize {
                match self {
                    $(catalogue!(@sized $shape $name v) => catalogue!(@size $shape v ($($ct)?) {$($t),*}),)*
                }
            }

            /// Decode a payload of the given type code.
            pub fn decode(msg_type: u8, payload: &[u8]) -> Result<Message, MessageError> {
                let t = MsgType::from_code(msg_type).ok_or(MessageError::UnknownType(msg_type))?;
                let want = match t {
                    $(MsgType::$name => catalogue!(@len $shape payload ($($ct)?) {$($t),*}),)*
                };
                let extended = t.extensible() && payload.len() > want;
                if payload.len() != want && !extended {
                    return Err(MessageError::Length { msg_type, got: payload.len() });
                }
                let field = |field| MessageError::Field { msg_type, field };
                let mut r = Rd(payload);
                Ok(match t {
                    $(MsgType::$name => catalogue!(@get r field $shape $name {$($f: $t),*} ($($ct)?)),)*
                })
            }
        }
    };

    ($($entries:tt)*) => {
        catalogue!(@munch [] [] $($entries)*);
    };
}
