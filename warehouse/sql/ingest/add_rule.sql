-- One of the profile's rules, in profile order. Grain: one row per rule.
insert into rules (rule_no, accident_type, rule)
values ($i, $type, $rule)
