"""Safety: one pure health verdict from the age of every input a flight depends on."""
