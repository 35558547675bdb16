# The include rule of docs/ARCHITECTURE.md, checked over graph/ and nodes/.
r2m_test(include_rule_test SOURCES include_rule_test.cpp include_rule.cpp LIBS r2m_deps)
