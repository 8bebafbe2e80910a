//! Arrow helpers shared by the message encodings: typed downcasts with named errors.

use std::sync::Arc;

use arrow::array::{
    Array, ArrayRef, BooleanArray, Float32Array, ListArray, PrimitiveArray, StructArray,
};
use arrow::buffer::{OffsetBuffer, ScalarBuffer};
use arrow::datatypes::{ArrowPrimitiveType, DataType, Field};

use crate::MsgError;

pub(crate) fn wrong_type(
    msg: &'static str,
    field: &str,
    expected: &str,
    found: &DataType,
) -> MsgError {
    MsgError::WrongType {
        msg,
        field: field.to_string(),
        expected: expected.to_string(),
        found: format!("{found:?}"),
    }
}

pub(crate) fn check_len(
    msg: &'static str,
    field: &str,
    expected: usize,
    found: usize,
) -> Result<(), MsgError> {
    if expected == found {
        Ok(())
    } else {
        Err(MsgError::WrongLength {
            msg,
            field: field.to_string(),
            expected,
            found,
        })
    }
}

/// A flat primitive array without nulls, as its values buffer (no copy).
pub(crate) fn flat<T: ArrowPrimitiveType>(
    msg: &'static str,
    field: &str,
    array: &dyn Array,
) -> Result<ScalarBuffer<T::Native>, MsgError> {
    let typed = array
        .as_any()
        .downcast_ref::<PrimitiveArray<T>>()
        .ok_or_else(|| {
            wrong_type(
                msg,
                field,
                &format!("{:?}", T::DATA_TYPE),
                array.data_type(),
            )
        })?;
    if typed.null_count() > 0 {
        return Err(MsgError::Invalid {
            msg,
            field: field.to_string(),
            reason: format!("{} null values", typed.null_count()),
        });
    }
    Ok(typed.values().clone())
}

/// A one-row struct array, with a named error otherwise.
pub(crate) fn one_row_struct<'a>(
    msg: &'static str,
    array: &'a ArrayRef,
) -> Result<&'a StructArray, MsgError> {
    let s = array
        .as_any()
        .downcast_ref::<StructArray>()
        .ok_or_else(|| wrong_type(msg, "<payload>", "Struct", array.data_type()))?;
    check_len(msg, "<rows>", 1, s.len())?;
    Ok(s)
}

pub(crate) fn column<'a>(
    msg: &'static str,
    s: &'a StructArray,
    name: &str,
) -> Result<&'a ArrayRef, MsgError> {
    s.column_by_name(name).ok_or_else(|| MsgError::Missing {
        msg,
        field: name.to_string(),
    })
}

/// The values of row 0 of a list column, or `None` when that row is null.
pub(crate) fn list_row0(
    msg: &'static str,
    s: &StructArray,
    name: &str,
) -> Result<Option<ArrayRef>, MsgError> {
    let col = column(msg, s, name)?;
    let list = col
        .as_any()
        .downcast_ref::<ListArray>()
        .ok_or_else(|| wrong_type(msg, name, "List", col.data_type()))?;
    if list.is_null(0) {
        return Ok(None);
    }
    Ok(Some(list.value(0)))
}

/// A one-row list array holding `values` (no copy of the values).
pub(crate) fn list_of(values: ArrayRef, nullable_row: bool) -> (Field, ArrayRef) {
    let item = Arc::new(Field::new("item", values.data_type().clone(), false));
    let len = values.len();
    let list = ListArray::new(
        item.clone(),
        OffsetBuffer::from_lengths([len]),
        values,
        None,
    );
    let field = Field::new("_", DataType::List(item), nullable_row);
    (field, Arc::new(list))
}

/// A one-row list column that is null (an absent optional buffer).
pub(crate) fn null_list(item_type: DataType) -> (Field, ArrayRef) {
    let item = Arc::new(Field::new("item", item_type, false));
    let list = ListArray::new_null(item.clone(), 1);
    (Field::new("_", DataType::List(item), true), Arc::new(list))
}

pub(crate) fn f32_array(values: ScalarBuffer<f32>) -> ArrayRef {
    Arc::new(Float32Array::new(values, None))
}

pub(crate) fn bool_array(values: &[bool]) -> ArrayRef {
    Arc::new(BooleanArray::from(values.to_vec()))
}

/// Build a struct array from named columns.
pub(crate) fn struct_of(columns: Vec<(&str, (Field, ArrayRef))>) -> ArrayRef {
    let (fields, arrays): (Vec<_>, Vec<_>) = columns
        .into_iter()
        .map(|(name, (field, array))| (Arc::new(field.with_name(name)), array))
        .unzip();
    Arc::new(StructArray::new(fields.into(), arrays, None))
}

/// Reject NaN or infinite values in a field that must be finite.
pub(crate) fn finite(msg: &'static str, field: &str, values: &[f32]) -> Result<(), MsgError> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(MsgError::Invalid {
            msg,
            field: field.to_string(),
            reason: format!("element {i} is {}", values[i]),
        }),
    }
}
