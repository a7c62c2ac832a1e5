-- report_types from an "in" rule: a rule column's value (trimmed, upper-cased) is in $values.
-- Grain: one row per (source, report_id, accident_type); an earlier rule for the type wins.
insert or ignore into report_types (source, report_id, accident_type, rule)
select $source, report_id, $type, $rule
from classified
where status = 'new'
  and list_has_any($values, list_transform(rule_inputs[$i], lambda v: upper(trim(v))))
