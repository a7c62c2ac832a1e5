-- CPSC's rule for an unstable national estimate (docs/priors.md, DESIGN §1b), one definition for
-- the object and the pair tables: fewer than `min_reports` reports, an estimate below
-- `min_estimate`, or a coefficient of variation above `max_cv`. `design`: the batches carry the
-- survey design (else the flag is null). The reason lists every condition met, or is null.
create or replace temp macro cpsc_unstable(design, reports, estimate, cv, min_reports, min_estimate, max_cv) as
    case when design then (reports < min_reports or estimate < min_estimate or coalesce(cv > max_cv, false)) end;

create or replace temp macro cpsc_unstable_reason(reports, estimate, cv, min_reports, min_estimate, max_cv) as
    nullif(concat_ws('; ',
        case when reports < min_reports then printf('fewer than %d reports (%d)', min_reports, reports) end,
        case when estimate < min_estimate then printf('estimate %.0f below %.0f', estimate, min_estimate) end,
        case when cv > max_cv then printf('cv %.1f%% above %.0f%%', 100 * cv, 100 * max_cv) end
    ), '');
