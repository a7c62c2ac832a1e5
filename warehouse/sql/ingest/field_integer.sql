-- A positive integer id (a PSU) as canonical text, a fragment as field_age.sql: '89' and '89.0' are
-- both '89'; 0, negative, fractional or non-numeric text is null.
case when try_cast({raw} as double) >= 1 and try_cast({raw} as double) = floor(try_cast({raw} as double))
          and try_cast({raw} as double) < 9e15
     then cast(cast(try_cast({raw} as double) as bigint) as varchar) end
