-- Reclassify: remove the accident types of batch $batch_id's reports (insert_types.sql then types
-- them again). Grain: none (a delete).
delete from report_types as t
using reports as r
where r.batch_id = $batch_id and t.source = r.source and t.report_id = r.report_id
