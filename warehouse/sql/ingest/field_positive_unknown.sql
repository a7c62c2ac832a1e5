-- A positive number has no "unknown" code: any non-empty text that is not one is invalid.
false
