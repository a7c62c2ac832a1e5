-- Whether an age field's text means "unknown" (NEISS: 0), counted as missing rather than invalid.
coalesce(try_cast({raw} as double) = 0, false)
