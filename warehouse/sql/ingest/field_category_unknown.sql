-- Whether a categorical field's text is a known value that means "unknown" ('' in the table).
coalesce($keyed_{n} and $values_{n}[list_position($keys_{n}, upper({raw}))] = '', false)
