-- An age field as a struct (v := years, s := state), a fragment of report_fields.sql ({n} = the
-- field's number): empty or 0 = unknown (missing); 0 < age <= 120 years; with $neiss_{n}, the NEISS
-- codes 201–223 are 1–23 months (201 -> 1/12 year); anything else (999, text) is invalid.
case
    when r{n} is null or try_cast(r{n} as double) = 0 then struct_pack(v := null::double, s := 'missing')
    when $neiss_{n} and try_cast(r{n} as double) between 201 and 223
        then struct_pack(v := (try_cast(r{n} as double) - 200) / 12, s := 'ok')
    when try_cast(r{n} as double) > 0 and try_cast(r{n} as double) <= 120
        then struct_pack(v := try_cast(r{n} as double), s := 'ok')
    else struct_pack(v := null::double, s := 'invalid')
end
