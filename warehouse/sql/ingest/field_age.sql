-- An age field's value in years (a fragment of insert_reports.sql and field_counts.sql; {raw} = the
-- field's trimmed text, null when empty; {n} = its number): 0 < age <= 120 years; with $neiss_{n},
-- the NEISS codes 201–223 are 1–23 months (201 -> 1/12 year); anything else is null.
case
    when $neiss_{n} and try_cast({raw} as double) between 201 and 223 then (try_cast({raw} as double) - 200) / 12
    when try_cast({raw} as double) > 0 and try_cast({raw} as double) <= 120 then try_cast({raw} as double)
end
