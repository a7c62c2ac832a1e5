-- A positive number (a survey weight), a fragment as field_age.sql: a finite number > 0, else null.
case when try_cast({raw} as double) > 0 and isfinite(try_cast({raw} as double)) then try_cast({raw} as double) end
