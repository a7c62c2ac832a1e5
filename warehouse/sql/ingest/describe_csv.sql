-- The column names of a CSV file ($path). Grain: one row per column.
describe select * from read_csv($path, all_varchar = true, header = true)
